"""Check that the SDP core gives bit-identical results to a reference revision of it.

Extracts the ``sdp_ros`` package as it was at ``--ref`` (default: the merge base of HEAD and
``main``) with ``git archive`` into a temporary folder and imports its SDP modules next to the
working tree's (imported from this checkout, never the colcon ``install/`` copy that
``tools/env.sh`` puts first on ``PYTHONPATH``), then runs both on every depth frame of the given
frames folders and bags, plus variants of each frame (mirrored: the blind band on the other
side; resized to 1280x720 by nearest neighbour; float64; +inf / -inf / 0 / NaN injected), for a
grid of configurations (default and paper mode x rho x margin, plus every other option value).
Every field of the full-pipeline result (``run_sdp``'s ``SdpResult``; ``sdp_debug``'s
``SdpDebug`` in revisions before the rename) is compared exactly (arrays bit for bit, lists and
bounds by value), as are the public stage functions, wherever in ``sdp_ros.algorithms`` each
revision defines them. Prints the counts and exits 1 on the first mismatch.

    python tools/sdp_equivalence.py --data /work/shared/data --bags bags
"""
from __future__ import annotations

import argparse
from collections.abc import Iterator
import dataclasses
import importlib
import io
from pathlib import Path
import subprocess
import sys
import tarfile
import tempfile
import time
from types import ModuleType, SimpleNamespace
from typing import Any

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's sdp_ros before any installed copy

from sdp_ros.data.frames import load_frames  # noqa: E402 - after the path set-up

REAL_SETS = ('mosd_dev', 'mosd_clutter_dev', 'uois_realsense_tabletop', 'pcl_no_people',
             'rgbd_sod_dev')
BAGS = ('zed_corridor', 'zed_outdoor', 'bumblebee_desk', 'realsense_desk', 'kinect_corridor')
PACKAGE = 'sdp_ros'
#: The SDP API the comparison uses; each name is looked up in these modules, first hit wins.
SDP_MODULES = ('sdp', 'sdp_config', 'sdp_invalid_depth')
API = ('SdpConfig', 'run_sdp', 'salient_depth_partitioning', 'downscale_depth',
       'prepare_depth', 'depth_edges', 'filter_patches', 'patch_counts', 'bounding_roi')
#: Names of an older revision for the same functions.
OLD_NAMES = {'run_sdp': 'sdp_debug'}


def _api(modules: list[ModuleType], origin: str) -> SimpleNamespace:
    """The :data:`API` functions and classes found in ``modules``."""
    found: dict[str, Any] = {}
    for name in API:
        for alias in (name, OLD_NAMES.get(name)):
            hit = next((getattr(m, alias) for m in modules if alias and hasattr(m, alias)),
                       None)
            if hit is not None:
                found[name] = hit
                break
        else:
            raise SystemExit(f'{origin}: no {name} in {[m.__name__ for m in modules]}')
    return SimpleNamespace(origin=origin, **found)


def _sdp_modules() -> list[ModuleType]:
    out = []
    for name in SDP_MODULES:
        try:
            out.append(importlib.import_module(f'{PACKAGE}.algorithms.{name}'))
        except ModuleNotFoundError as exc:
            if exc.name != f'{PACKAGE}.algorithms.{name}':
                raise
    return out


def load_reference(ref: str, tmp: Path) -> SimpleNamespace:
    """The SDP API of ``sdp_ros`` at git revision ``ref``, extracted into ``tmp``.

    The revision's modules are imported under their own names with the checkout's
    ``sdp_ros`` modules set aside, then set aside themselves: each version's functions keep
    references to their own modules, so both stay usable side by side.
    """
    tar = subprocess.run(['git', 'archive', '--format=tar', ref, PACKAGE], check=True,
                         capture_output=True, cwd=ROOT).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as tf:
        tf.extractall(tmp, filter='data')
    ours = {k: sys.modules.pop(k) for k in list(sys.modules)
            if k == PACKAGE or k.startswith(PACKAGE + '.')}
    sys.path.insert(0, str(tmp))
    try:
        importlib.invalidate_caches()
        api = _api(_sdp_modules(), f'{ref}:{PACKAGE}')
    finally:
        sys.path.remove(str(tmp))
        for k in [k for k in sys.modules if k == PACKAGE or k.startswith(PACKAGE + '.')]:
            del sys.modules[k]
        sys.modules.update(ours)
    return api


def load_worktree() -> SimpleNamespace:
    """This checkout's SDP API."""
    return _api(_sdp_modules(), str(ROOT / PACKAGE))


new = load_worktree()


def configs(mod: SimpleNamespace, full: bool) -> list[tuple[str, Any]]:
    """``(label, cfg)`` pairs built from ``mod.SdpConfig`` (same labels for both modules)."""
    C = mod.SdpConfig
    out: list[tuple[str, Any]] = []
    rhos = (0, 2, 5, 8, 12) if full else (5,)
    margins = (0, 16, 48) if full else (0, 16)
    for rho in rhos:
        for m in margins:
            out.append((f'default rho={rho} margin={m}', C(rho=rho, margin_px=m)))
            out.append((f'paper rho={rho} margin={m}', C.paper(rho=rho, margin_px=m)))
    extra: list[dict[str, Any]] = [
        dict(edge_mode='log'), dict(edge_mode='metric', edge_threshold_m=0.05),
        dict(nan_policy='inpaint'), dict(nan_policy='far'), dict(recursive_split=False),
        dict(max_depth_m=13.0), dict(gamma=2), dict(gamma=1, min_height_px=64),
        dict(eq1_shifted_grid=False), dict(roi_mode='paper'), dict(border_band_frac=0.0),
        dict(border_band_frac=0.5), dict(far_hole_size=1), dict(far_hole_size=5),
        dict(far_hole_size=9), dict(patch_size=4, rho=3), dict(patch_size=7, rho=10),
        dict(min_height_px=32, min_width_px=16), dict(support_search_px=0),
        dict(edge_threshold_m=0.003), dict(gamma=3, margin_px=8),
    ]
    if not full:
        extra = extra[:8]
    for kw in extra:
        out.append(('default ' + ' '.join(f'{k}={v}' for k, v in kw.items()), C(**kw)))
    for kw in extra[:6]:
        out.append(('paper ' + ' '.join(f'{k}={v}' for k, v in kw.items()), C.paper(**kw)))
    return out


def variants(name: str, d: np.ndarray, rng: np.random.Generator) -> Iterator[tuple[str, Any]]:
    yield name, d
    yield name + ' mirrored', np.ascontiguousarray(d[:, ::-1])
    if d.shape != (720, 1280):
        yield name + ' @720p', cv2.resize(d, (1280, 720), interpolation=cv2.INTER_NEAREST)
    e = d.astype(np.float64)
    h, w = d.shape
    for value in (np.inf, -np.inf, 0.0, -1.0, np.nan):
        y, x = rng.integers(0, h, 3), rng.integers(0, w, 3)
        for yy, xx in zip(y, x, strict=True):
            e[yy:yy + rng.integers(1, 80), xx:xx + rng.integers(1, 80)] = value
    e[:, :3] = np.inf  # beyond range along the border: a known run, not a band
    yield name + ' float64+specials', e
    yield name + ' strided', d[::-1]  # a non-contiguous view


def frames(data: Path | None, bags: Path | None) -> Iterator[tuple[str, np.ndarray]]:
    if data is not None:
        for s in REAL_SETS:
            if (data / s).is_dir():
                for f in load_frames(frames=data / s):
                    yield f'{s}/{f.name}', f.depth_m
    if bags is not None:
        for b in BAGS:
            if (bags / b).is_dir():
                for f in load_frames(bag=bags / b):
                    yield f'{b}/{f.name}', f.depth_m
    # generated edge cases
    H, W = 360, 640
    yield 'all-nan', np.full((H, W), np.nan, np.float32)
    yield 'all-inf', np.full((H, W), np.inf, np.float32)
    yield 'flat', np.full((H, W), 3.0, np.float32)
    yield 'tiny 3x5', np.arange(15, dtype=np.float32).reshape(3, 5) + 1
    yield 'one column', np.linspace(1, 5, 200, dtype=np.float32)[:, None].copy()
    rng = np.random.default_rng(0)
    for k in range(8):
        d = np.full((H, W), 6.0, np.float32)
        for _ in range(rng.integers(1, 6)):
            y, x = rng.integers(0, H - 40), rng.integers(0, W - 20)
            d[y:y + rng.integers(20, 300), x:x + rng.integers(10, 200)] = rng.uniform(0.5, 5)
        d[rng.random((H, W)) < 0.02 * k] = np.nan
        if k % 2:
            d[:, :rng.integers(1, 60)] = np.nan  # a band
        if k % 3 == 0:
            d[:rng.integers(50, 200), :] = np.nan  # a far (sky) region
        yield f'random{k}', d


def same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)):
            return False
        if a.shape != b.shape or a.dtype != b.dtype:
            return False
        return bool(np.array_equal(np.ascontiguousarray(a).view(np.uint8),
                                    np.ascontiguousarray(b).view(np.uint8)))
    if isinstance(a, (list, tuple)):
        return (isinstance(b, (list, tuple)) and len(a) == len(b)
                and all(same(x, y) for x, y in zip(a, b, strict=True)))
    return bool(a == b) and type(a) is type(b)


def compare(label: str, ref: Any, got: Any) -> list[str]:
    bad = []
    for f in dataclasses.fields(ref):
        if not same(getattr(ref, f.name), getattr(got, f.name)):
            bad.append(f'{label}: field {f.name} differs')
    return bad


def stage_checks(label: str, d: np.ndarray, cfg_ref: Any, cfg_new: Any,
                 ref: SimpleNamespace) -> list[str]:
    """The public stage functions on the same inputs."""
    bad = []
    g = cfg_ref.gamma_for(d.shape[1])
    s_ref, s_new = ref.downscale_depth(d, g), new.downscale_depth(d, g)
    if not same(s_ref, s_new):
        bad.append(f'{label}: downscale_depth')
    p_ref, p_new = ref.prepare_depth(s_ref, cfg_ref), new.prepare_depth(s_ref, cfg_new)
    if not same(p_ref, p_new) and not (p_ref is None and p_new is None):
        bad.append(f'{label}: prepare_depth')
    e_ref, e_new = ref.depth_edges(s_ref, cfg_ref), new.depth_edges(s_ref, cfg_new)
    if not same(e_ref, e_new):
        bad.append(f'{label}: depth_edges')
    for shifted in (False, True):
        if not same(ref.filter_patches(e_ref, 5, 5, shifted),
                    new.filter_patches(e_ref, 5, 5, shifted)):
            bad.append(f'{label}: filter_patches shifted={shifted}')
    if not same(ref.patch_counts(e_ref, 5), new.patch_counts(e_ref, 5)):
        bad.append(f'{label}: patch_counts')
    if not same(ref.bounding_roi(e_ref), new.bounding_roi(e_ref)):
        bad.append(f'{label}: bounding_roi')
    return bad


def run(fn: Any, d: np.ndarray, cfg: Any) -> Any:
    """``fn(d, cfg)``, or the exception's type and message as a string."""
    try:
        return fn(d, cfg)
    except Exception as exc:  # noqa: BLE001 - compared between the two versions
        return f'{type(exc).__name__}: {exc}'


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--ref', default=None, help='git revision (default: merge-base HEAD main)')
    ap.add_argument('--data', type=Path, default=None, help='the shared real-data folder')
    ap.add_argument('--bags', type=Path, default=None, help='folder of the generated bags')
    ap.add_argument('--quick', action='store_true', help='fewer configurations')
    ap.add_argument('--no-variants', action='store_true', help='only the frames as recorded')
    args = ap.parse_args(argv)
    ref_rev = args.ref or subprocess.run(['git', 'merge-base', 'HEAD', 'main'], check=True,
                                         capture_output=True, text=True,
                                         cwd=ROOT).stdout.strip()
    with tempfile.TemporaryDirectory(prefix='sdp_ref_') as tmp:
        ref = load_reference(ref_rev, Path(tmp))
    return compare_all(args, ref, ref_rev)


def compare_all(args: argparse.Namespace, ref: SimpleNamespace, ref_rev: str) -> int:
    """Run both versions on every input and configuration (:func:`main`)."""
    cv2.setNumThreads(1)
    cfg_pairs = list(zip(configs(ref, not args.quick), configs(new, not args.quick),
                         strict=True))
    rng = np.random.default_rng(1)
    n_inputs = n_calls = n_frames = 0
    rois = 0
    t0 = time.perf_counter()
    failures: list[str] = []
    for name, depth in frames(args.data, args.bags):
        n_frames += 1
        for vname, d in (variants(name, depth, rng) if not args.no_variants
                         else [(name, depth)]):
            n_inputs += 1
            for (label, c_ref), (_, c_new) in cfg_pairs:
                a, b = run(ref.run_sdp, d, c_ref), run(new.run_sdp, d, c_new)
                n_calls += 1
                if isinstance(a, str) or isinstance(b, str):
                    if a != b:
                        failures.append(f'{vname} [{label}]: {a!r} vs {b!r}')
                    continue
                rois += len(a.rois)
                failures += compare(f'{vname} [{label}]', a, b)
                if not same(ref.salient_depth_partitioning(d, c_ref),
                            new.salient_depth_partitioning(d, c_new)):
                    failures.append(f'{vname} [{label}]: salient_depth_partitioning')
            for (label, c_ref), (_, c_new) in cfg_pairs[:2]:  # default, paper
                if isinstance(run(ref.run_sdp, d, c_ref), str):
                    continue
                failures += stage_checks(f'{vname} [{label}]', d, c_ref, c_new, ref)
            if failures:
                print('\n'.join(failures[:20]))
                print(f'FAILED after {n_calls} comparisons')
                return 1
    print(f'{new.origin} identical to {ref_rev[:10]}: {n_frames} frames, {n_inputs} '
          f'inputs (with variants), {len(cfg_pairs)} configurations, {n_calls} run_sdp '
          f'comparisons ({rois} ROIs), {time.perf_counter() - t0:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
