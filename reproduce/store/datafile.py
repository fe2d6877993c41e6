"""A data-only file for nested checkpoints: numpy arrays and plain values (dicts, lists,
tuples, strings, numbers, booleans, None), as one ``.npz`` whose arrays are loaded with
``allow_pickle=False`` and whose structure is JSON. Unlike a pickle, reading it cannot
run code, so a checkpoint in a shared or downloaded results folder is safe to resume from.
Torch- and Paddle-free (PARL's driver writes its ``resume.npz`` with it)."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np

STRUCTURE = "__structure__"
"""The npz entry holding the JSON skeleton (arrays appear in it as ``{"__array__": key}``)."""
FORMAT = "mpt-nce datafile 1"


def dumps(obj) -> bytes:
    """``obj`` as npz bytes; ``TypeError`` naming the path of a value of another type."""
    arrays: dict[str, np.ndarray] = {}

    def enc(x, where: str):
        if isinstance(x, np.ndarray):
            if x.dtype.hasobject:
                raise TypeError(f"{where}: an array of Python objects is not data")
            key = f"a{len(arrays)}"
            arrays[key] = x
            return {"__array__": key}
        if isinstance(x, np.generic):  # a numpy scalar keeps its dtype
            value = x.item()
            if not isinstance(value, bool | int | float | str):
                raise TypeError(f"{where}: a numpy {x.dtype} scalar is not data here")
            return {"__scalar__": x.dtype.str, "value": value}
        # plain values as themselves: JSON keeps numbers exactly (NaN and inf included)
        if x is None or isinstance(x, bool | int | float | str):
            return x
        if isinstance(x, tuple):
            return {"__tuple__": [enc(v, f"{where}[{i}]") for i, v in enumerate(x)]}
        if isinstance(x, list):
            return [enc(v, f"{where}[{i}]") for i, v in enumerate(x)]
        if isinstance(x, dict):
            if all(isinstance(k, str) and not k.startswith("__") for k in x):
                return {k: enc(v, f"{where}.{k}") for k, v in x.items()}
            return {"__items__": [[enc(k, f"{where} key"), enc(v, f"{where}[{k!r}]")]
                                  for k, v in x.items()]}  # fmt: skip
        raise TypeError(f"{where}: {type(x).__name__} is not data (arrays and plain values)")

    skeleton = json.dumps({"format": FORMAT, "data": enc(obj, "checkpoint")}, allow_nan=True)
    buf = io.BytesIO()
    np.savez(buf, **arrays, **{STRUCTURE: np.frombuffer(skeleton.encode(), np.uint8)})
    return buf.getvalue()


def loads(data: bytes, where: str | Path = "checkpoint"):
    """The object ``dumps`` wrote; ``ValueError`` naming ``where`` and the reason for a file
    that is not one (a pickle, an array of objects, a damaged or truncated file)."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            meta = json.loads(z[STRUCTURE].tobytes().decode())
            if not isinstance(meta, dict) or meta.get("format") != FORMAT:
                raise ValueError(f"not a {FORMAT!r} file")
            arrays = {k: z[k] for k in z.files if k != STRUCTURE}
    except (ValueError, KeyError, OSError, zipfile.BadZipFile, EOFError) as err:
        raise ValueError(f"{where}: not a data-only checkpoint, so it is not loaded "
                         f"({type(err).__name__}: {err})") from err  # fmt: skip

    def dec(x):
        if isinstance(x, list):
            return [dec(v) for v in x]
        if not isinstance(x, dict):
            return x
        if "__array__" in x:
            return arrays[x["__array__"]]
        if "__scalar__" in x:
            return np.dtype(x["__scalar__"]).type(x["value"])
        if "__tuple__" in x:
            return tuple(dec(v) for v in x["__tuple__"])
        if "__items__" in x:
            return {_key(dec(k)): dec(v) for k, v in x["__items__"]}
        return {k: dec(v) for k, v in x.items()}

    try:
        return dec(meta["data"])
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(
            f"{where}: not a data-only checkpoint, so it is not loaded "
            f"(its structure is damaged: {type(err).__name__}: {err})"
        ) from err


def _key(k):
    return tuple(k) if isinstance(k, list) else k
