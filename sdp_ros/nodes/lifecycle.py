"""Managed (lifecycle) variants of the RGB-D nodes: ``ros2 run sdp_ros <node> --managed``.

:func:`managed` turns an :class:`~sdp_ros.nodes.rgbd_base.RgbdNodeBase` subclass into an rclpy
``LifecycleNode`` with the standard lifecycle services (``~/change_state``, ``~/get_state``,
...; drive it with ``ros2 lifecycle set <node> configure`` or a launch file's lifecycle
events).
The node starts *unconfigured* and takes no input: its parameters (declared, validated and
settable as for the unmanaged node), publishers and ``/diagnostics`` exist from the start, so
*configure* has nothing left to allocate; *activate* subscribes the inputs (the next
synchronized pair is processed), *deactivate* destroys the input subscriptions (no message is
taken or converted: no CPU spent on frames), *cleanup* and *shutdown* leave the inputs
unsubscribed. Unmanaged stays the default, so ``ros2 run`` without ``--managed`` is unchanged.
"""
from __future__ import annotations

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

__all__ = ['AUTOSTART_FLAG', 'MANAGED_FLAG', 'managed', 'wants_autostart', 'wants_managed']

#: Command-line flag (before ``--ros-args``) that selects the managed variant.
MANAGED_FLAG = '--managed'
#: With :data:`MANAGED_FLAG`: configure and activate at start-up (what a launch file's
#: ``autostart`` does), so the node runs at once but can still be deactivated later.
AUTOSTART_FLAG = '--autostart'

_CACHE: dict[type, type] = {}


def wants_managed(argv: list[str]) -> bool:
    """Whether ``argv`` asks for the managed variant (:data:`MANAGED_FLAG` before
    ``--ros-args``)."""
    head = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    return MANAGED_FLAG in head


def wants_autostart(argv: list[str]) -> bool:
    """Whether ``argv`` asks a managed node to configure and activate itself at start-up
    (:data:`AUTOSTART_FLAG` before ``--ros-args``, together with :data:`MANAGED_FLAG`)."""
    head = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    return wants_managed(argv) and AUTOSTART_FLAG in head


def managed(node_class: type) -> type:
    """The lifecycle variant of an RGB-D node class (module docstring); cached per class."""
    if not hasattr(node_class, 'subscribe_inputs'):
        raise TypeError(f'{node_class.__name__} has no subscribe_inputs: not an RGB-D node')
    if node_class in _CACHE:
        return _CACHE[node_class]

    class Managed(node_class, LifecycleNode):  # type: ignore[valid-type, misc]
        MANAGED = True

        def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
            self.stats['lifecycle_configure'] += 1
            return TransitionCallbackReturn.SUCCESS

        def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
            self.subscribe_inputs()
            self.stats['lifecycle_activate'] += 1
            return super().on_activate(state)

        def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
            self.unsubscribe_inputs()
            return super().on_deactivate(state)

        def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
            self.unsubscribe_inputs()
            return TransitionCallbackReturn.SUCCESS

        def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
            self.unsubscribe_inputs()
            return TransitionCallbackReturn.SUCCESS

        def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
            self.unsubscribe_inputs()
            return TransitionCallbackReturn.SUCCESS

    Managed.__name__ = Managed.__qualname__ = f'Managed{node_class.__name__}'
    _CACHE[node_class] = Managed
    return Managed
