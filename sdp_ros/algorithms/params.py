"""Parameter declarations: each tunable value is described once, next to its config field.

An algorithm's frozen config dataclass declares a field with :func:`param` (default, meaning,
unit in the name, range or choices); :func:`config_params` turns the fields into
:class:`ParamSpec` records, from which the nodes declare their ROS parameters (descriptors,
ranges, runtime validation) and ``sdp_ros.tools.param_docs`` writes the ``config/*.yaml`` files
and the parameter tables of ``docs/nodes/*.md``. Values that only a node has (an output switch,
a queue depth) are :class:`ParamSpec` records in the node, which is then their one place.
Pure: no rclpy, no message types.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
import math
from typing import Any

__all__ = ['PARAM_METADATA_KEY', 'ParamSpec', 'config_params', 'param', 'spec_of']

#: Key of a field's ``metadata`` that holds its :class:`ParamSpec` (without a name yet).
PARAM_METADATA_KEY = 'sdp_ros.param'

Scalar = bool | int | float | str


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name (with its unit, e.g. ``max_depth_m``), default and limits.

    Attributes
    ----------
    name : str
        Parameter name; ends in its unit where it has one (``_m``, ``_px``, ``_s``).
    default : bool, int, float or str
        Default value; its type is the parameter's type.
    description : str
        What the value means (the descriptor's description and the docs' "Meaning").
    min, max : float, optional
        Inclusive range of a number (both or neither).
    choices : tuple of str, optional
        Allowed values of a string.
    read_only : bool
        Cannot be changed after start-up.
    """

    name: str
    default: Scalar
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False

    def __post_init__(self) -> None:
        if type(self.default) not in (bool, int, float, str):
            raise ValueError(f'{self.name}: default must be bool, int, float or str, '
                             f'got {type(self.default).__name__}')
        if (self.min is None) != (self.max is None):
            raise ValueError(f'{self.name}: give both min and max or neither')
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f'{self.name}: min {self.min} > max {self.max}')
        if self.choices is not None and not isinstance(self.default, str):
            raise ValueError(f'{self.name}: choices are for string parameters')
        if not self.description:
            raise ValueError(f'{self.name}: a description is required')
        reason = self.check(self.default)
        if reason:
            raise ValueError(f'default of {reason}')

    @property
    def type_name(self) -> str:
        """The ROS type: ``bool``, ``int``, ``double`` or ``string``."""
        return {bool: 'bool', int: 'int', float: 'double', str: 'string'}[type(self.default)]

    def check(self, value: Any) -> str | None:
        """Return a reason string if ``value`` is not acceptable, else None."""
        want = type(self.default)
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, want) or (want is int and isinstance(value, bool)):
            return f'{self.name}: expected {want.__name__}, got {type(value).__name__}'
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                return f'{self.name}: must be finite'
            if self.min is not None and value < self.min:
                return f'{self.name}: {value} < minimum {self.min}'
            if self.max is not None and value > self.max:
                return f'{self.name}: {value} > maximum {self.max}'
        if self.choices is not None and value not in self.choices:
            return f'{self.name}: {value!r} not one of {self.choices}'
        return None


def param(default: Any, description: str, *, min: float | None = None,
          max: float | None = None, choices: Iterable[str] | None = None,
          read_only: bool = False, ros_default: Scalar | None = None) -> Any:
    """A dataclass field that is also a ROS parameter of the node that runs the config.

    Parameters
    ----------
    default : Any
        The field's default.
    description : str
        Meaning, with the unit and the paper's equation or section where there is one.
    min, max : float, optional
        Inclusive range of a number.
    choices : iterable of str, optional
        Allowed values of a string.
    read_only : bool
        The node cannot take a new value at runtime.
    ros_default : bool, int, float or str, optional
        The parameter's default where the field's cannot be a ROS value (e.g. ``0`` for a
        field whose default ``None`` means "automatic"); the node maps it back.

    Returns
    -------
    dataclasses.Field
        ``field(default=default, metadata={PARAM_METADATA_KEY: {...}})``.
    """
    info = {'description': description, 'min': min, 'max': max,
            'choices': None if choices is None else tuple(choices), 'read_only': read_only,
            'ros_default': ros_default}
    return field(default=default, metadata={PARAM_METADATA_KEY: info})


def spec_of(cls: Any, name: str, **overrides: Any) -> ParamSpec:
    """The :class:`ParamSpec` of field ``name`` of config class ``cls`` (``overrides`` replace
    any of its attributes, e.g. another ``default`` for one node)."""
    for f in fields(cls):
        if f.name == name:
            info = f.metadata.get(PARAM_METADATA_KEY)
            if info is None:
                raise KeyError(f'{cls.__name__}.{name} is not declared with param()')
            default = info['ros_default'] if info['ros_default'] is not None else f.default
            if default is MISSING:
                raise ValueError(f'{cls.__name__}.{name} has no default')
            kw = {'name': name, 'default': default, 'description': info['description'],
                  'min': info['min'], 'max': info['max'], 'choices': info['choices'],
                  'read_only': info['read_only'], **overrides}
            return ParamSpec(**kw)
    raise KeyError(f'{cls.__name__} has no field {name!r}')


def config_params(cls: Any, *, exclude: Iterable[str] = (),
                  overrides: Mapping[str, Mapping[str, Any]] | None = None
                  ) -> tuple[ParamSpec, ...]:
    """The :class:`ParamSpec` of every field of ``cls`` declared with :func:`param`, in field
    order, except ``exclude``; ``overrides[name]`` replaces attributes of one spec."""
    if not (isinstance(cls, type) and is_dataclass(cls)):
        raise TypeError(f'{cls!r} is not a dataclass')
    skip = set(exclude)
    over = overrides or {}
    return tuple(spec_of(cls, f.name, **over.get(f.name, {})) for f in fields(cls)
                 if PARAM_METADATA_KEY in f.metadata and f.name not in skip)
