"""The parameter files and docs tables are derived from the code and fail on drift."""
from __future__ import annotations

from pathlib import Path
import shutil

import pytest
import yaml

from sdp_ros.algorithms.params import ParamSpec
from sdp_ros.tools import param_docs

REPO = Path(__file__).resolve().parents[2]


def test_committed_files_match_the_code() -> None:
    assert param_docs.main(['--check']) == 0


def _copy(tmp_path: Path) -> Path:
    for t in param_docs.targets():
        dst = tmp_path / t.path
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(REPO / t.path, dst)
    return tmp_path


@pytest.mark.parametrize('path, old, new', [
    ('config/sdp.yaml', 'margin_px: 0', 'margin_px: 16'),
    ('config/saliency.yaml', 'fg_weight: ', 'fg_weightx: '),
    ('docs/nodes/sdp_node.md', '| `rho` | int | `5` |', '| `rho` | int | `6` |'),
    ('docs/nodes/common.md', '`slop_s` | double', '`slop_s` | int'),
])
def test_drift_is_found_and_rewritten(tmp_path: Path, path: str, old: str, new: str,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    root = _copy(tmp_path)
    text = (root / path).read_text()
    assert old in text
    (root / path).write_text(text.replace(old, new, 1))
    assert param_docs.main(['--check', '--root', str(root)]) == 1
    assert path in capsys.readouterr().err
    assert param_docs.main(['--root', str(root)]) == 0
    assert (root / path).read_text() == text
    assert param_docs.main(['--check', '--root', str(root)]) == 0


def test_yaml_loads_as_the_declared_defaults() -> None:
    for t in param_docs.targets():
        if not t.path.endswith('.yaml'):
            continue
        doc = yaml.safe_load((REPO / t.path).read_text())
        assert list(doc) == ['/**'], t.path
        values = doc['/**']['ros__parameters']
        assert list(values) == [s.name for s in t.specs], t.path
        for s in t.specs:
            assert values[s.name] == s.default and type(values[s.name]) is type(s.default), \
                (t.path, s.name)
        if 'people_detector' not in t.path:  # its own colour transport is in its file
            assert not set(values) & set(param_docs.CAMERA_PARAMS)


@pytest.mark.parametrize('value', [True, False, 0, -3, 0.0, 1e-6, 2.5, 1e20, 'raw', 'on',
                                   'yes', 'null', '', '0.5', 'a b', "it's", 'compressedDepth',
                                   '/tmp/x.json'])
def test_yaml_value_round_trips(value: bool | int | float | str) -> None:
    loaded = yaml.safe_load(f'k: {param_docs.yaml_value(value)}')['k']
    assert loaded == value and type(loaded) is type(value)


def test_table_rows() -> None:
    specs = (ParamSpec('a_m', 1.5, 'len | m', 0.0, 10.0, read_only=True),
             ParamSpec('mode', 'x', 'mode', choices=('x', 'y')), ParamSpec('on', True, 'switch'))
    rows = param_docs.render_table(specs).splitlines()
    assert rows[2] == '| `a_m` | double | `1.5` | [0, 10] | len \\| m (read-only) |'
    assert rows[3] == '| `mode` | string | `x` | x, y | mode |'
    assert rows[4] == '| `on` | bool | `true` |  | switch |'
