"""``reproduce config --describe``: every config field of a run, its default and its
docstring (which names the D-ID of the reading it selects). The configs are pydantic
dataclasses built with ``use_attribute_docstrings``, so the docstrings written under the
fields are their descriptions and the code stays the one place they are written."""

from __future__ import annotations

import dataclasses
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
    for name, default, doc in rows:
        out.append(f"{name} = {default}" if default else f"{name}:")
        if doc:
            out += ["    " + line for line in textwrap.wrap(doc, 84)]
    return "\n".join(out)
