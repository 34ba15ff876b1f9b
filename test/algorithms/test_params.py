"""Parameter declarations: ParamSpec checks, param() fields, config_params()."""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import pytest

from sdp_ros.algorithms.params import ParamSpec, config_params, param, spec_of


@dataclass(frozen=True)
class _Cfg:
    radius_px: int = param(3, 'radius, px', min=1, max=9)
    mode: str = param('a', 'mode', choices=('a', 'b'))
    auto: int | None = param(None, 'auto size (0 = auto)', min=0, max=5, ros_default=0)
    gain: float = param(0.5, 'gain', min=0.0, max=1.0, read_only=True)
    internal: int = field(default=7)


def test_config_params_in_field_order_with_metadata() -> None:
    specs = config_params(_Cfg)
    assert [s.name for s in specs] == ['radius_px', 'mode', 'auto', 'gain']
    r, m, a, g = specs
    assert (r.default, r.min, r.max, r.description) == (3, 1, 9, 'radius, px')
    assert m.choices == ('a', 'b') and m.min is None
    assert a.default == 0  # ros_default stands in for None
    assert g.read_only and not r.read_only
    assert [s.name for s in config_params(_Cfg, exclude=('mode',))] == \
        ['radius_px', 'auto', 'gain']
    over = config_params(_Cfg, overrides={'radius_px': {'default': 5}})[0]
    assert over.default == 5 and over.max == 9
    assert spec_of(_Cfg, 'gain', default=1.0).default == 1.0
    with pytest.raises(KeyError, match='not declared'):
        spec_of(_Cfg, 'internal')
    with pytest.raises(KeyError, match='no field'):
        spec_of(_Cfg, 'nope')
    with pytest.raises(TypeError):
        config_params(int)


def test_check_types_ranges_choices() -> None:
    s = ParamSpec('x_m', 1.0, 'x', 0.0, 2.0)
    assert s.check(2) is None and s.check(0.0) is None and s.check(2.0) is None
    assert 'expected float, got bool' in (s.check(True) or '')
    assert '< minimum' in (s.check(-1e-9) or '') and '> maximum' in (s.check(2.0001) or '')
    assert 'finite' in (s.check(math.nan) or '') and 'finite' in (s.check(math.inf) or '')
    i = ParamSpec('n', 2, 'n', 1, 3)
    assert 'expected int, got bool' in (i.check(False) or '')
    assert 'expected int, got float' in (i.check(2.0) or '')
    assert i.check(1) is None and i.check(3) is None and i.check(4) and i.check(0)
    c = ParamSpec('m', 'a', 'm', choices=('a', 'b'))
    assert c.check('b') is None and 'not one of' in (c.check('c') or '')
    assert [ParamSpec('b', True, 'b').type_name, i.type_name, s.type_name, c.type_name] == \
        ['bool', 'int', 'double', 'string']


@pytest.mark.parametrize('kw, match', [
    (dict(default=[1]), 'must be bool, int, float or str'),
    (dict(default=1, min=0), 'both min and max'),
    (dict(default=1, min=2, max=1), 'min 2 > max 1'),
    (dict(default=1, choices=('a',)), 'choices are for string'),
    (dict(default=1, description=''), 'description is required'),
    (dict(default=5, min=0, max=3), 'default of p: 5 > maximum 3'),
    (dict(default='c', choices=('a', 'b')), 'not one of'),
])
def test_bad_declarations_rejected(kw: dict, match: str) -> None:
    args = {'name': 'p', 'description': 'd', **kw}
    with pytest.raises(ValueError, match=match):
        ParamSpec(**args)
