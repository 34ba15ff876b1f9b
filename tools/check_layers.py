"""Check that sdp_ros's imports point down the layers and never in a circle.

Layers, lowest first (``docs/design.md``)::

    algorithms -> messages -> nodes -> data -> evaluation -> tools

A module may import from its own layer or a lower one. Every ``import`` statement counts,
including those inside functions (a lazy import is still a dependency). Also checked:

* no import cycle among sdp_ros modules, inside a layer or across layers;
* ``algorithms`` imports only the standard library, numpy, OpenCV, scikit-image and SciPy
  (no rclpy, no message types), and importing all of it loads no rclpy or rosidl module;
* ``messages`` imports no rclpy (message types only);
* the top-level modules (``sdp_ros/__init__.py``, ``entry_points.py``) import nothing of ours.

Usage: ``python tools/check_layers.py [--root PATH/TO/sdp_ros] [--no-runtime]``; exit 1 with
one line per violation.
"""
from __future__ import annotations

import argparse
import ast
from dataclasses import dataclass
import os
from pathlib import Path
import subprocess
import sys

LAYERS = ('algorithms', 'messages', 'nodes', 'data', 'evaluation', 'tools')
PACKAGE = 'sdp_ros'
#: Third-party top-level imports the algorithm layer may use.
ALGORITHM_THIRD_PARTY = {'numpy', 'cv2', 'skimage', 'scipy'}
ROS_PREFIXES = ('rclpy', 'rcl_interfaces', 'rosidl', 'rmw', 'builtin_interfaces')


@dataclass(frozen=True)
class Import:
    module: str  # the importing module, e.g. sdp_ros.nodes.sdp_node
    target: str  # what it imports, resolved to a module where possible
    line: int


def module_name(root: Path, path: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix('')
    parts = list(rel.parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def discover(root: Path) -> dict[str, Path]:
    return {module_name(root, p): p for p in sorted(root.rglob('*.py'))}


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> list[Import]:
    """Every import in ``path``; ``from pkg import mod`` resolves to ``pkg.mod`` if a module."""
    tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
    is_pkg = path.name == '__init__.py'
    out: list[Import] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend(Import(name, a.name, node.lineno) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split('.') if is_pkg else name.split('.')[:-1]
                base = base[:len(base) - (node.level - 1)]
                src = '.'.join(base + ([node.module] if node.module else []))
            else:
                src = node.module or ''
            for a in node.names:
                sub = f'{src}.{a.name}'
                out.append(Import(name, sub if sub in modules else src, node.lineno))
    return out


def layer_of(module: str) -> int | None:
    """Index in :data:`LAYERS`; -1 for the top-level package modules; None if not ours."""
    parts = module.split('.')
    if parts[0] != PACKAGE:
        return None
    if len(parts) >= 2 and parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    return -1


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), or a self-import."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph.get(v, ()):
                cycles.append(sorted(comp))

    sys.setrecursionlimit(max(10000, sys.getrecursionlimit()))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def static_violations(root: Path) -> list[str]:
    modules = discover(root)
    stdlib = set(sys.stdlib_module_names)
    problems: list[str] = []
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for mod, path in modules.items():
        here = layer_of(mod)
        assert here is not None
        rel = path.relative_to(root.parent)
        for imp in imports_of(mod, path, modules):
            top = imp.target.split('.')[0]
            there = layer_of(imp.target)
            where = f'{rel}:{imp.line}'
            if there is not None:
                if imp.target in modules and imp.target != mod:
                    graph[mod].add(imp.target)
                if here == -1 and imp.target != PACKAGE:
                    problems.append(f'{where}: top-level module {mod} imports {imp.target}')
                elif there > here >= 0:
                    problems.append(f'{where}: {LAYERS[here]} module {mod} imports '
                                    f'{imp.target} of the higher layer {LAYERS[there]}')
                continue
            if here == LAYERS.index('algorithms') and top not in stdlib \
                    and top not in ALGORITHM_THIRD_PARTY and top != '__future__':
                problems.append(f'{where}: algorithms module {mod} imports {imp.target} '
                                f'(allowed: stdlib, {", ".join(sorted(ALGORITHM_THIRD_PARTY))})')
            if here == LAYERS.index('messages') and top.startswith(ROS_PREFIXES[0]):
                problems.append(f'{where}: messages module {mod} imports {imp.target} '
                                '(message types only, no rclpy)')
    for comp in find_cycles(graph):
        problems.append('import cycle: ' + ' <-> '.join(comp))
    return problems


def runtime_violations(root: Path) -> list[str]:
    """Import every algorithms module in a fresh interpreter; no ROS module may get loaded."""
    modules = [m for m in discover(root) if layer_of(m) == 0]
    code = ('import importlib, sys\n'
            f'for m in {modules!r}:\n'
            '    importlib.import_module(m)\n'
            f'bad = sorted(m for m in sys.modules if m.split(".")[0].startswith({ROS_PREFIXES!r})'
            ' or m.split(".")[0].endswith("_msgs"))\n'
            'print("\\n".join(bad))\n')
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(root.parent), env.get('PYTHONPATH', '')])
    r = subprocess.run([sys.executable, '-c', code], cwd=root.parent, env=env,
                       capture_output=True, text=True)
    if r.returncode != 0:
        return [f'importing the algorithms layer failed:\n{r.stderr.strip()}']
    return [f'importing the algorithms layer loads {m}' for m in r.stdout.split()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--root', type=Path,
                    default=Path(__file__).resolve().parent.parent / PACKAGE,
                    help='the sdp_ros package folder to check')
    ap.add_argument('--no-runtime', action='store_true',
                    help='static checks only (no import of the algorithms layer)')
    args = ap.parse_args(argv)
    root = args.root.resolve()
    problems = static_violations(root)
    if not args.no_runtime and not problems:
        problems += runtime_violations(root)
    for p in problems:
        print(p, file=sys.stderr)
    if problems:
        return 1
    print(f'layers ok: {len(discover(root))} modules, imports point down, no cycles')
    return 0


if __name__ == '__main__':
    sys.exit(main())
