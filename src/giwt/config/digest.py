"""Rerun digests: the config keys each pipeline entry point declares it reads, and a
digest of their values, so a rule reruns exactly when something it reads changes.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from giwt.config.base import BOOKKEEPING_SECTIONS, ConfigError


def reads(*keys: str) -> Callable:
    """Declare the config sections (``world``) or dotted keys (``data.scenes``) that a
    pipeline entry point reads: its rule's rerun digest is built from them.

    The declaration lives next to the function, as ``fn.config_reads``; leave out only the
    bookkeeping sections (:data:`BOOKKEEPING_SECTIONS`), which never change a result.
    """
    for key in keys:
        if key.partition(".")[0] in BOOKKEEPING_SECTIONS:
            raise ValueError(f"reads({key!r}): {BOOKKEEPING_SECTIONS} are bookkeeping, not reads")

    def mark(fn: Callable) -> Callable:
        fn.config_reads = tuple(keys)
        return fn

    return mark


def _module_source(module: str) -> Path:
    """The source file of ``module`` (``giwt.train.loop``), found without importing it."""
    import importlib.util

    top, *rest = module.split(".")
    spec = importlib.util.find_spec(top)
    if spec is None or spec.origin is None:
        raise ConfigError(f"entry point module {module}: no such module")
    path = Path(spec.origin)
    if rest:
        base = Path(next(iter(spec.submodule_search_locations))).joinpath(*rest)
        path = base / "__init__.py" if base.is_dir() else base.with_suffix(".py")
    if not path.is_file():
        raise ConfigError(f"entry point module {module}: no source file {path}")
    return path


@functools.lru_cache(maxsize=None)
def _module_tree(module: str):
    """The parsed source of ``module`` (an ``ast.Module``), parsed once."""
    import ast

    path = _module_source(module)
    return ast.parse(path.read_text(), filename=str(path))


@functools.lru_cache(maxsize=None)
def _module_names(module: str) -> dict:
    """The module-level ``NAME = ...`` statements and ``from giwt... import NAME`` sources of
    a module, from its source (the names a ``@reads`` declaration may use).
    """
    import ast

    tree = _module_tree(module)
    names: dict = {}
    for node in tree.body:
        if isinstance(node, ast.Assign):
            for target in node.targets:
                if isinstance(target, ast.Name):
                    names[target.id] = node.value
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value:
            names[node.target.id] = node.value
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                names[alias.asname or alias.name] = (node.module, alias.name)
    return names


def _static_value(module: str, node, seen: frozenset = frozenset()):
    """The value of expression ``node`` of ``module``, its names resolved from the sources
    (our own code, never data) and evaluated with no builtins.
    """
    import ast

    namespace = {}
    defs = _module_names(module)
    for name in {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}:
        if (module, name) in seen or name not in defs:
            continue  # a comprehension's own variable
        source = defs[name]
        if isinstance(source, tuple):
            namespace[name] = _static_value(
                source[0], _name_node(source[0], source[1]), seen | {(module, name)}
            )
        else:
            namespace[name] = _static_value(module, source, seen | {(module, name)})
    code = compile(ast.Expression(body=node), f"<{module}>", "eval")
    return eval(code, {"__builtins__": {}}, namespace)  # noqa: S307 - repo source, no builtins


def _name_node(module: str, name: str):
    """The expression assigned to module-level ``name`` in ``module``'s source."""
    source = _module_names(module).get(name)
    if source is None:
        raise ConfigError(f"{module} has no module-level {name}")
    if isinstance(source, tuple):
        return _name_node(*source)
    return source


@functools.lru_cache(maxsize=None)
def declared_reads(entry: str) -> tuple[str, ...]:
    """The config keys an entry point ``module:function`` declares it reads.

    Read from the ``@reads(...)`` decorator in the module's source, not by importing the
    module, so that parsing the workflow (once per job on a cluster) never imports torch; the
    test suite checks that this agrees with the imported function's ``config_reads``.

    Raises:
        ConfigError: no such function, or no ``@reads`` declaration.
    """
    import ast

    module, _, name = entry.partition(":")
    for node in _module_tree(module).body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.name == name:
            break
    else:
        raise ConfigError(
            f"entry point {entry}: {_module_source(module)} defines no function {name}"
        )
    for deco in node.decorator_list:
        func = deco.func if isinstance(deco, ast.Call) else None
        if (isinstance(func, ast.Name) and func.id == "reads") or (
            isinstance(func, ast.Attribute) and func.attr == "reads"
        ):
            args = ast.Tuple(elts=list(deco.args), ctx=ast.Load())
            return tuple(_static_value(module, ast.fix_missing_locations(args)))
    raise ConfigError(f"entry point {entry} declares no config reads (giwt.config.reads)")


def config_digest(
    cfg: DictConfig, keys: Sequence[str], replace: dict[str, object] | None = None
) -> str:
    """A digest of the resolved values of ``keys`` in ``cfg`` (``replace`` sets dotted
    keys first, as a rule's own overrides do): it changes exactly when one of them does.

    Raises:
        ConfigError: a key that is not in the config.
    """
    import hashlib
    import json

    values = {}
    for key in keys:
        if OmegaConf.select(cfg, key, default=_MISSING) is _MISSING:
            raise ConfigError(f"declared config read {key!r} is not in the config")
        v = OmegaConf.select(cfg, key)
        values[key] = OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
    for key, v in (replace or {}).items():
        head, _, rest = key.partition(".")
        if key in values:
            values[key] = v
        elif head in values and isinstance(values[head], dict):
            node = values[head]
            *path, leaf = rest.split(".")
            for part in path:
                node = node[part]
            node[leaf] = v
    blob = json.dumps(values, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


_MISSING = object()
