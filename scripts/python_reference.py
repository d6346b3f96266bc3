#!/usr/bin/python3
"""docs/python.md: the Python module's reference, from its own signatures and docstrings.

    PYTHONPATH=build/python /usr/bin/python3 scripts/python_reference.py > docs/python.md

A test fails when docs/python.md differs from this script's output.
"""
import inspect

import gameplan
import gameplan.torch


def doc(obj) -> str:
    d = inspect.getdoc(obj)
    return d.strip() if d else "(no docstring)"


def signature(name, obj) -> str:
    try:
        return f"{name}{inspect.signature(obj)}"
    except (TypeError, ValueError):
        return name


def block(text: str) -> str:
    """A docstring as Markdown: its indented examples kept as code, the rest as prose."""
    return text.replace("\n    ", "\n        ") if "\n    " in text else text


out = ["# The Python module", "",
       "[Back to the README](../README.md). `import gameplan` with `PYTHONPATH=build/python` and Debian's "
       "`/usr/bin/python3`. This page is printed by `scripts/python_reference.py` from the module's own "
       "signatures and docstrings (a test fails when they differ).", "",
       block(doc(gameplan)), ""]
functions = [n for n in gameplan.__all__ if inspect.isfunction(getattr(gameplan, n))]
classes = [n for n in gameplan.__all__ if inspect.isclass(getattr(gameplan, n))]
out += ["## Functions", ""]
for name in functions:
    f = getattr(gameplan, name)
    out += [f"### `gameplan.{name}`", "", "```python", signature(name, f), "```", "", block(doc(f)), ""]
out += ["## Classes", ""]
for name in classes:
    c = getattr(gameplan, name)
    out += [f"### `gameplan.{name}`", "", block(doc(c)), ""]
    members = []
    for m, v in sorted(vars(c).items()):
        if m.startswith("_"):
            continue
        target = v.__func__ if isinstance(v, (classmethod, staticmethod)) else v
        if inspect.isfunction(target):
            members.append(f"- `{signature(m, target)}`" + (f": {inspect.getdoc(target).splitlines()[0]}"
                                                            if inspect.getdoc(target) else ""))
        elif isinstance(v, property):
            members.append(f"- `{m}`" + (f": {inspect.getdoc(v).splitlines()[0]}" if inspect.getdoc(v) else ""))
    if members:
        out += members + [""]
out += ["## gameplan.torch", "", block(doc(gameplan.torch)), ""]
for name in ("equilibrium",):
    f = getattr(gameplan.torch, name)
    out += [f"### `gameplan.torch.{name}`", "", "```python", signature(name, f), "```", "", block(doc(f)), ""]
print("\n".join(out).rstrip() + "\n", end="")
