"""``reproduce config --describe``: every config field of a run, its default and its
docstring (which names the D-ID of the reading it selects). The configs are pydantic
dataclasses built with ``use_attribute_docstrings``, so the docstrings written under the
fields are their descriptions and the code stays the one place they are written."""

from __future__ import annotations

import dataclasses
import inspect
import textwrap
from functools import cache


@cache
def field_docs(cls: type) -> dict[str, str]:
    """``{field: docstring}`` of a config class; a subclass that redeclares a field without
    a docstring keeps its base's."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        for name, info in getattr(klass, "__pydantic_fields__", {}).items():
            if info.description:
                docs[name] = " ".join(info.description.split())
    return docs


def describe(obj, prefix: str = "") -> list[tuple[str, str, str]]:
    """``(name, default, doc)`` for every field of the dataclass instance ``obj``, nested
    configs flattened with dotted names (``env.mutation.growth``)."""
    rows = []
    docs = field_docs(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            rows.append((name, "", docs.get(f.name, "")))
            rows += describe(value, f"{name}.")
        else:
            rows.append((name, repr(value), docs.get(f.name, "")))
    return rows


def describe_run(experiment: str) -> str:
    """The whole config of one run of ``experiment``: the run's own fields, the scene's
    (``env.*``, settable with ``--set env.<field>=...``) and the learners'."""
    from .config import ExperimentConfig

    cfg = ExperimentConfig(experiment=experiment)
    rows = [r for r in describe(cfg) if r[0] != "env"]
    rows += describe(cfg.scene_config(), "env.")
    out = [f"Every field of a {experiment} run: name = default, then what it means. "
           "Set one with --set NAME=VALUE (JSON values).", ""]  # fmt: skip
    return "\n".join(out + _lines(rows))


def factory_parameters(factory) -> list[inspect.Parameter] | None:
    """The keyword arguments ``factory`` takes, as its signature names them; one that
    forwards ``**kwargs`` (PettingZoo's ``parallel_wrapper_fn`` around ``raw_env``) is
    followed through the callables it closes over. None where no signature names them."""
    for _ in range(4):
        try:
            params = list(inspect.signature(factory).parameters.values())
        except (TypeError, ValueError):
            return None
        named = [p for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
        if named or not any(p.kind is p.VAR_KEYWORD for p in params):
            return named
        inner = [c.cell_contents for c in getattr(factory, "__closure__", None) or ()
                 if callable(getattr(c, "cell_contents", None))]  # fmt: skip
        if len(inner) != 1:
            return None
        factory = inner[0]
    return None


def describe_env_run(spec: str) -> str:
    """The whole config of a ``reproduce train --env`` run (``env_run.EnvRunConfig``: the
    run's fields and the learners') and the keyword arguments of ``spec``'s factory
    (``env.*``, settable with ``--set env.KEY=VALUE``; the default is the factory's)."""
    from .any_env import load_factory
    from .env_run import EnvRunConfig

    params = factory_parameters(load_factory(spec))
    cfg = EnvRunConfig(experiment=spec)
    rows = []
    for row in describe(cfg):
        rows.append(row)
        if row[0] != "env":
            continue
        if params is None:
            rows.append(("env.*", "", f"{spec} takes **kwargs and no signature names them; "
                         "see its documentation."))  # fmt: skip
        for p in params or ():
            kind = "" if p.annotation is p.empty else f" ({_annotation(p.annotation)})"
            default = "(required)" if p.default is p.empty else repr(p.default)
            rows.append((f"env.{p.name}", default, f"Keyword argument of {spec}{kind}; "
                         "not set: the factory's default."))  # fmt: skip
    out = [f"Every field of a --env {spec} run: name = default, then what it means. "
           "Set one with --set NAME=VALUE (JSON values); env.* are the factory's keyword "
           "arguments, and the env folder's name says which were set "
           "(<results>/env_runs/<MODULE>.<FACTORY>@k=v,...).", ""]  # fmt: skip
    return "\n".join(out + _lines(rows))


def _annotation(annotation) -> str:
    return annotation if isinstance(annotation, str) else getattr(
        annotation, "__name__", repr(annotation))  # fmt: skip


def _lines(rows: list[tuple[str, str, str]]) -> list[str]:
    out = []
    for name, default, doc in rows:
        out.append(f"{name} = {default}" if default else f"{name}:")
        if doc:
            out += ["    " + line for line in textwrap.wrap(doc, 84)]
    return out
