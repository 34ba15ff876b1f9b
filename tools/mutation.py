"""Mutation check of the pure modules (mutmut), one module at a time: which planted bugs survive?

Run it on a module before changing it (``make mutation MODULES=sync``), and again after adding
tests: every mutant mutmut makes of the module (a flipped comparison, a changed constant, a
dropped argument, ...) is run against that module's tests only, and a mutant that no test
notices is a *survivor*. Survivors are either killed with a precise test or, when the mutant
cannot change behaviour (an equivalent mutant), recorded as accepted in
``docs/results/mutation.md`` (the table between the ``accepted-mutants`` markers), which this
script reads. Not part of CI: a module takes minutes.

Each module runs in its own work directory ``out/mutation/<module>/`` (symlinks to ``sdp_ros/``
and ``test/``, a generated ``setup.cfg`` with the ``[mutmut]`` section, mutmut's ``mutants/``
copy), so the checkout is never modified and the results of one module never mix with
another's. A run starts from a fresh copy (mutmut's cache would otherwise keep results made
with older code or tests).

Usage::

    python tools/mutation.py sync image_io        # the named modules
    python tools/mutation.py --list               # modules and their tests
    python tools/mutation.py det_metrics --tests test/evaluation/test_det_metrics.py
    python tools/mutation.py sync --report-only   # re-read the last run's results
    python tools/mutation.py discovery_fusion --functions fuse_ranking box_iou

A module entry may name the functions it is restricted to (``discovery_rules``: the ranking
step of ``discovery.py``, whose whole file takes hours); ``--functions`` overrides that
(exact names as the summary prints them: ``func`` or ``Class.method``). Only those functions'
mutants are run and counted; the others stay unchecked.

Output: a summary line per module (mutants, killed, timeouts, survivors, accepted, kill rate)
and ``out/mutation/<module>/survivors.md`` with the diff of every survivor, accepted or not.
The kill rate counts a timeout as killed (the mutant hangs the tests) and excludes accepted
equivalent mutants from the denominator; the raw rate (accepted counted as survivors) is shown
too. Exit status 1 if a module is below ``--fail-under`` (percent, default 0).
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / 'out' / 'mutation'
ACCEPTED_DOC = ROOT / 'docs' / 'results' / 'mutation.md'
BEGIN, END = '<!-- accepted-mutants: begin -->', '<!-- accepted-mutants: end -->'


@dataclass(frozen=True)
class Module:
    """A pure module and the tests that are meant to pin it down."""

    path: str
    tests: tuple[str, ...]
    #: Functions to mutate (``func`` or ``Class.method``); empty = the whole file.
    functions: tuple[str, ...] = ()


#: Pure modules (algorithms, messages, evaluation metrics) and their tests. Tests of other
#: layers are left out on purpose: a module's own tests should catch its bugs.
MODULES: dict[str, Module] = {
    'sync': Module('sdp_ros/messages/sync.py',
                   ('test/messages/test_sync.py', 'test/system/test_fuzz.py')),
    'image_io': Module('sdp_ros/messages/image_io.py',
                       ('test/messages/test_image_io.py', 'test/system/test_fuzz.py')),
    'compressed': Module('sdp_ros/messages/compressed.py', ('test/messages/test_compressed.py',)),
    'camera_info': Module('sdp_ros/messages/camera_info.py',
                          ('test/messages/test_camera_info.py',)),
    'det_metrics': Module('sdp_ros/evaluation/det_metrics.py',
                          ('test/evaluation/test_det_metrics.py',)),
    'saliency_metrics': Module('sdp_ros/evaluation/saliency_metrics.py',
                               ('test/evaluation/test_saliency_metrics.py',
                                'test/evaluation/test_saliency_baselines.py')),
    'sdp': Module('sdp_ros/algorithms/sdp.py',
                  ('test/algorithms/test_sdp.py', 'test/algorithms/test_sdp_reference.py')),
    'bd_segmentation': Module('sdp_ros/algorithms/bd_segmentation.py',
                              ('test/algorithms/test_bd_saliency.py',
                               'test/algorithms/test_bd_saliency_reference.py')),
    'bd_depth': Module('sdp_ros/algorithms/bd_depth.py',
                       ('test/algorithms/test_bd_saliency.py',
                        'test/algorithms/test_bd_saliency_reference.py')),
    'sdp_invalid_depth': Module('sdp_ros/algorithms/sdp_invalid_depth.py',
                                ('test/algorithms/test_sdp.py',
                                 'test/algorithms/test_sdp_reference.py')),
    'sdp_support': Module('sdp_ros/algorithms/sdp_support.py',
                          ('test/algorithms/test_sdp.py',
                           'test/algorithms/test_sdp_reference.py')),
    'sdp_workspace': Module('sdp_ros/algorithms/sdp_workspace.py',
                            ('test/algorithms/test_sdp.py',
                             'test/algorithms/test_sdp_reference.py')),
    'sdp_config': Module('sdp_ros/algorithms/sdp_config.py',
                         ('test/algorithms/test_sdp.py',
                          'test/algorithms/test_sdp_reference.py')),
    'bd_saliency': Module('sdp_ros/algorithms/bd_saliency.py',
                          ('test/algorithms/test_bd_saliency.py',
                           'test/algorithms/test_bd_saliency_reference.py')),
    'discovery': Module('sdp_ros/algorithms/discovery.py',
                        ('test/algorithms/test_discovery.py',
                         'test/algorithms/test_discovery_overlap_reference.py',
                         'test/algorithms/test_discovery_fusion_reference.py',
                         'test/algorithms/test_discovery_lead_fusion.py')),
    # Eqs. 1-8 of the BD model and the attention order built on them: region geometry and BD
    # (Eqs. 4-7), colour delegation and RS (Eqs. 1-3), the combination (Eq. 8) and the order.
    'bd_regions': Module('sdp_ros/algorithms/bd_regions.py',
                         ('test/algorithms/test_bd_saliency.py',
                          'test/algorithms/test_bd_saliency_reference.py')),
    'bd_color': Module('sdp_ros/algorithms/bd_color.py',
                       ('test/algorithms/test_bd_saliency.py',
                        'test/algorithms/test_bd_saliency_reference.py')),
    'bd_equations': Module('sdp_ros/algorithms/bd_saliency.py',
                           ('test/algorithms/test_bd_saliency.py',
                            'test/algorithms/test_bd_saliency_reference.py'),
                           ('_minmax', 'combine_terms', '_attention')),
    # Sec. III-C overlap rule (30 %) and the late-fusion ranking (lead and NMS fusion, dedup).
    'discovery_overlap': Module('sdp_ros/algorithms/segment_selection.py',
                                ('test/algorithms/test_discovery.py',
                                 'test/algorithms/test_discovery_overlap_reference.py')),
    'discovery_fusion': Module('sdp_ros/algorithms/discovery_fusion.py',
                               ('test/algorithms/test_discovery.py',
                                'test/algorithms/test_discovery_fusion_reference.py',
                                'test/algorithms/test_discovery_lead_fusion.py')),
    'discovery_rules': Module('sdp_ros/algorithms/discovery.py',
                              ('test/algorithms/test_discovery.py',
                               'test/algorithms/test_discovery_overlap_reference.py',
                               'test/algorithms/test_discovery_fusion_reference.py',
                               'test/algorithms/test_discovery_lead_fusion.py'),
                              ('rank_candidates',)),
    # The calibrated interleaving of the sources in the NMS fusion (decision offsets).
    'discovery_offsets': Module('sdp_ros/algorithms/discovery_ranking.py',
                                ('test/algorithms/test_discovery.py',
                                 'test/algorithms/test_discovery_fusion_reference.py'),
                                ('SvmModel.offsets', 'SvmModel.decision_function')),
    'focus_tracking': Module('sdp_ros/algorithms/focus_tracking.py',
                             ('test/algorithms/test_focus_tracking.py',)),
    'vocus2': Module('sdp_ros/algorithms/vocus2.py', ('test/algorithms/test_vocus2.py',
                                                      'test/algorithms/test_vocus2_internals.py')),
    # Issue 23: the conventions of inputs from other producers and the evaluation rules.
    'detections': Module('sdp_ros/messages/detections.py',
                         ('test/messages/test_detections_conventions.py',
                          'test/messages/test_vision_msgs_interface.py')),
    'sdp_regions': Module('sdp_ros/evaluation/sdp_regions.py',
                          ('test/evaluation/test_rules_both_sides.py',),
                          ('boxes_inside', 'box_coverage')),
    'discovery_metrics': Module('sdp_ros/evaluation/discovery_metrics.py',
                                ('test/evaluation/test_rules_both_sides.py',),
                                ('_box', 'box_iou_matrix', 'mask_iou_matrix',
                                 'precision_recall_at')),
    'frames': Module('sdp_ros/data/frames.py',
                     ('test/data/test_frames_conventions.py',
                      'test/evaluation/test_rules_both_sides.py'),
                     ('boxes_from_instances', 'iter_frames_folder')),
    # Issue 23: internals that only an end-to-end score checked before.
    'segmentation3d_growing': Module('sdp_ros/algorithms/segmentation3d.py',
                                     ('test/algorithms/test_segmentation3d_internals.py',),
                                     ('_flood', '_grow_patches')),
    'discovery_features': Module('sdp_ros/algorithms/discovery_features.py',
                                 ('test/algorithms/test_discovery_features_reference.py',),
                                 ('hu_moments', 'pool_features')),
}

#: mutmut statuses that count as "the tests noticed the mutant".
DETECTED = {'killed', 'timeout', 'segfault'}


@dataclass(frozen=True)
class Accepted:
    """One accepted (equivalent) mutant from the docs table."""

    module: str
    function: str
    original: str
    mutant: str
    why: str


@dataclass
class Survivor:
    name: str
    status: str
    function: str
    original: str
    mutant: str
    diff: str
    accepted: Accepted | None = None


@dataclass
class ModuleResult:
    module: str
    counts: dict[str, int] = field(default_factory=dict)
    survivors: list[Survivor] = field(default_factory=list)
    stale: list[Accepted] = field(default_factory=list)

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    @property
    def detected(self) -> int:
        return sum(n for s, n in self.counts.items() if s in DETECTED)

    @property
    def n_accepted(self) -> int:
        return sum(1 for s in self.survivors if s.accepted is not None)

    def rate(self, exclude_accepted: bool = True) -> float:
        denominator = self.total - (self.n_accepted if exclude_accepted else 0)
        return 100.0 * self.detected / denominator if denominator else float('nan')


# --------------------------------------------------------------------------- accepted table


def _cell(text: str) -> str:
    text = text.strip().replace('\\|', '|')
    if len(text) >= 2 and text.startswith('`') and text.endswith('`'):
        text = text[1:-1]
    return text.strip()


def _split_row(line: str) -> list[str]:
    # Split on '|' not preceded by a backslash (code cells may contain an escaped '\|').
    return [_cell(c) for c in re.split(r'(?<!\\)\|', line.strip().strip('|'))]


def read_accepted(doc: Path = ACCEPTED_DOC) -> list[Accepted]:
    """Rows of the accepted-mutants tables: module | function | original | mutant | why.

    Every table between a pair of markers counts (one per section of the doc, so that
    modules reviewed on different branches merge without touching each other's table)."""
    if not doc.is_file():
        return []
    text = doc.read_text(encoding='utf-8')
    if BEGIN not in text or END not in text:
        raise SystemExit(f'{doc}: missing the {BEGIN} ... {END} markers')
    bodies = [part.split(END, 1)[0] for part in text.split(BEGIN)[1:]]
    rows = []
    for line in '\n'.join(bodies).splitlines():
        if not line.strip().startswith('|'):
            continue
        cells = _split_row(line)
        if len(cells) != 5:
            raise SystemExit(f'{doc}: accepted-mutants row needs 5 cells: {line!r}')
        if cells[0].lower() == 'module' or set(cells[0]) <= set('-: '):
            continue  # header / separator
        rows.append(Accepted(*cells))
    return rows


# --------------------------------------------------------------------------- mutmut driving


def _function_of(mutant_name: str, dotted_module: str) -> str:
    """``pkg.mod.xǁClassǁmethod__mutmut_3`` -> ``Class.method``; ``pkg.mod.x_func__mutmut_1``
    -> ``func``."""
    rest = mutant_name[len(dotted_module) + 1:]
    rest = re.sub(r'__mutmut_\d+$', '', rest)
    if rest.startswith('x\u01c1'):
        return '.'.join(p for p in rest[2:].split('\u01c1') if p)
    return rest[2:] if rest.startswith('x_') else rest


def _changed_lines(diff: str) -> tuple[str, str]:
    minus, plus = [], []
    for line in diff.splitlines():
        if line.startswith(('---', '+++')):
            continue
        if line.startswith('-'):
            minus.append(line[1:].strip())
        elif line.startswith('+'):
            plus.append(line[1:].strip())
    return ' / '.join(minus), ' / '.join(plus)


def _mutmut(workdir: Path, *args: str, capture: bool = True) -> str:
    exe = shutil.which('mutmut')
    if exe is None:
        raise SystemExit('mutmut not found: bash tools/setup.sh && source tools/env.sh')
    proc = subprocess.run([exe, *args], cwd=workdir, text=True, check=False,
                          stdout=subprocess.PIPE if capture else None,
                          stderr=subprocess.STDOUT if capture else None)
    if proc.returncode != 0:
        out = proc.stdout or ''
        raise SystemExit(f'mutmut {" ".join(args)} failed ({proc.returncode}) in {workdir}\n'
                         f'{out[-4000:]}')
    return proc.stdout or ''


_DIFF_SCRIPT = '''
import json, sys
from mutmut.__main__ import find_mutant, get_diff_for_mutant
out = {}
for name in json.load(sys.stdin):
    out[name] = get_diff_for_mutant(name, path=find_mutant(name).path)
json.dump(out, sys.stdout)
'''


def _diffs(workdir: Path, names: list[str]) -> dict[str, str]:
    """Diff of every named mutant, from one interpreter (``mutmut show`` per mutant takes
    seconds each on a loaded machine)."""
    if not names:
        return {}
    proc = subprocess.run([sys.executable, '-c', _DIFF_SCRIPT], cwd=workdir, text=True,
                          input=json.dumps(names), capture_output=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f'reading mutant diffs failed in {workdir}:\n{proc.stderr[-4000:]}')
    diffs: dict[str, str] = json.loads(proc.stdout)
    return diffs


def prepare(name: str, module: Module, tests: tuple[str, ...]) -> Path:
    """Fresh work directory for ``name`` with its ``[mutmut]`` configuration."""
    missing = [t for t in (module.path, *tests) if not (ROOT / t).exists()]
    if missing:
        raise SystemExit(f'{name}: missing {", ".join(missing)}')
    work = OUT / name
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    for link in ('sdp_ros', 'test', 'config'):  # config/: node defaults, the discovery SVM
        (work / link).symlink_to(ROOT / link, target_is_directory=True)
    shutil.copy2(ROOT / 'pytest.ini', work / 'pytest.ini')
    lines = [
        '[mutmut]',
        'source_paths = sdp_ros',
        f'only_mutate = {module.path}',
        'pytest_add_cli_args_test_selection =',
        *(f'    {t}' for t in tests),
        'pytest_add_cli_args =',
        '    -p',
        '    no:cacheprovider',
        'also_copy =',
        '    pytest.ini',
        '    config',
        # The node tests are not selected; never track what the unselected layers import.
        'use_git_change_detection = false',
        '',
    ]
    (work / 'setup.cfg').write_text('\n'.join(lines), encoding='utf-8')
    return work


def _mutant_pattern(dotted_module: str, function: str) -> str:
    """mutmut name pattern of every mutant of ``func`` / ``Class.method`` (see
    :func:`_function_of`)."""
    if '.' in function:
        cls, meth = function.split('.', 1)
        return f'{dotted_module}.x\u01c1{cls}\u01c1{meth}__mutmut_*'
    return f'{dotted_module}.x_{function}__mutmut_*'


def run(work: Path, max_children: int, patterns: tuple[str, ...] = ()) -> None:
    log = work / 'mutmut.log'
    args = ['run', '--max-children', str(max_children), *patterns]
    if sys.stdout.isatty():
        _mutmut(work, *args, capture=False)
    else:
        log.write_text(_mutmut(work, *args), encoding='utf-8')


def collect(name: str, module: Module, work: Path, accepted: list[Accepted]) -> ModuleResult:
    """Parse ``mutmut results`` and the survivors' diffs; match them to the accepted table
    (only the mutants of ``module.functions`` when it names some)."""
    dotted = module.path[:-3].replace('/', '.')
    result = ModuleResult(name)
    survivors_raw = []
    for line in _mutmut(work, 'results', '--all', 'true').splitlines():
        m = re.match(r'\s*(\S+): (.+)$', line)
        if not m or not m.group(1).startswith(dotted + '.'):
            continue
        if module.functions and _function_of(m.group(1), dotted) not in module.functions:
            continue
        status = m.group(2).strip()
        result.counts[status] = result.counts.get(status, 0) + 1
        if status not in DETECTED:
            survivors_raw.append((m.group(1), status))
    mine = [a for a in accepted if a.module == name]
    used: set[Accepted] = set()
    diffs = _diffs(work, [m for m, _ in survivors_raw])
    for mutant, status in survivors_raw:
        diff = diffs[mutant]
        original, mutated = _changed_lines(diff)
        function = _function_of(mutant, dotted)
        match = next((a for a in mine if (a.function, a.original, a.mutant)
                      == (function, original, mutated)), None)
        if match is not None:
            used.add(match)
        result.survivors.append(Survivor(mutant, status, function, original, mutated,
                                         diff.strip(), match))
    result.stale = [a for a in mine if a not in used]
    return result


def write_report(result: ModuleResult, work: Path) -> Path:
    def code(s: str) -> str:
        return '`' + s.replace('|', '\\|') + '`'

    lines = [f'# Mutation survivors: {result.module}', '',
             f'{result.total} mutants, {result.detected} detected '
             f'({result.counts.get("timeout", 0)} by timeout), '
             f'{len(result.survivors)} survivors of which {result.n_accepted} accepted; '
             f'kill rate {result.rate():.1f} % (raw {result.rate(False):.1f} %).', '',
             'Rows to paste into the accepted table of docs/results/mutation.md (after '
             'checking that the mutant really is equivalent):', '']
    new = [s for s in result.survivors if s.accepted is None]
    lines += [f'| {result.module} | {code(s.function)} | {code(s.original)} | '
              f'{code(s.mutant)} | WHY |' for s in new]
    for s in result.survivors:
        tag = 'accepted: ' + s.accepted.why if s.accepted else 'NOT ACCEPTED'
        lines += ['', f'## {s.name} ({s.status}; {tag})', '', '```diff', s.diff, '```']
    if result.stale:
        lines += ['', '## Accepted rows that matched no survivor (stale: remove them)', '']
        lines += [f'- {a.function}: {a.original} -> {a.mutant}' for a in result.stale]
    path = work / 'survivors.md'
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    ap.add_argument('modules', nargs='*', help=f'modules to check: {", ".join(MODULES)}')
    ap.add_argument('--list', action='store_true', help='list the modules and their tests')
    ap.add_argument('--tests', nargs='+', help='test files / node ids instead of the defaults '
                    '(only with one module)')
    ap.add_argument('--functions', nargs='+',
                    help="mutate only these functions ('func' or 'Class.method'; only with one "
                    "module; default: the entry's own restriction, if any)")
    ap.add_argument('--max-children', type=int, default=max(1, os.cpu_count() or 1),
                    help='parallel mutant workers (default: CPU count)')
    ap.add_argument('--report-only', action='store_true',
                    help="do not run: re-read the last run's results in out/mutation/")
    ap.add_argument('--fail-under', type=float, default=0.0,
                    help='exit 1 if a kill rate (accepted excluded) is below this percent')
    args = ap.parse_args(argv)
    if args.list or not args.modules:
        for name, mod in MODULES.items():
            print(f'{name:18s} {mod.path}\n{"":18s} tests: {" ".join(mod.tests)}')
            if mod.functions:
                print(f'{"":18s} functions: {" ".join(mod.functions)}')
        return 0 if args.list else 2
    unknown = [m for m in args.modules if m not in MODULES]
    if unknown:
        ap.error(f'unknown module(s) {", ".join(unknown)}; choose from {", ".join(MODULES)}')
    if (args.tests or args.functions) and len(args.modules) != 1:
        ap.error('--tests and --functions need exactly one module')
    accepted = read_accepted()
    results = []
    for name in args.modules:
        module = MODULES[name]
        if args.functions:
            module = Module(module.path, module.tests, tuple(args.functions))
        tests = tuple(args.tests) if args.tests else module.tests
        work = OUT / name
        if not args.report_only:
            only = f' (functions: {" ".join(module.functions)})' if module.functions else ''
            print(f'[mutation] {name}: mutating {module.path}{only}; tests: {" ".join(tests)}',
                  flush=True)
            work = prepare(name, module, tests)
            dotted = module.path[:-3].replace('/', '.')
            run(work, args.max_children,
                tuple(_mutant_pattern(dotted, f) for f in module.functions))
        elif not (work / 'mutants').is_dir():
            raise SystemExit(f'{name}: no previous run in {work}')
        result = collect(name, module, work, accepted)
        report = write_report(result, work)
        results.append(result)
        print(f'[mutation] {name}: survivors listed in {report.relative_to(ROOT)}', flush=True)
    print(f'\n{"module":18s} {"mutants":>7s} {"killed":>7s} {"timeout":>7s} {"survived":>8s} '
          f'{"accepted":>8s} {"kill rate":>9s} {"raw":>6s}')
    failed = False
    for r in results:
        print(f'{r.module:18s} {r.total:7d} {r.detected - r.counts.get("timeout", 0):7d} '
              f'{r.counts.get("timeout", 0):7d} {len(r.survivors):8d} {r.n_accepted:8d} '
              f'{r.rate():8.1f}% {r.rate(False):5.1f}%')
        for s in r.survivors:
            if s.accepted is None:
                print(f'    survivor {s.function}: {s.original}  ->  {s.mutant}  [{s.status}]')
        for a in r.stale:
            print(f'    stale accepted row {a.function}: {a.original} -> {a.mutant}')
        failed |= r.rate() < args.fail_under
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
