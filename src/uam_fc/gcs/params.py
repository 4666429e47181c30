"""MAVLink parameters (PX4 conventions) over the controller configuration.

Every gain, rate, limit, switch and timeout of :class:`uam_fc.control.params.ControllerParams`
is one entry of :data:`PARAM_TABLE`, built from its declaration in
:mod:`uam_fc.control.param_table` (which also gives the dataclass defaults and the
loader's bounds, so the three cannot drift apart): an upper-case name of at most 16 characters, a wire
type (``FLOAT`` or ``INT32``; booleans and enums are ``INT32``), the path of the value in
``ControllerParams`` (a vector element carries its index), the limits the YAML loaders
enforce (exclusive bounds stay exclusive), unit, description and whether a new value only
takes effect at the next start (``reboot_required``: loop rates, the torque-KF backend and
the navigation odometry rate).

:class:`ParamStore` holds the current values for a ground-station link: it refuses what
the loaders would refuse (ranges, types, and the rules that tie fields together such as
rates dividing ``inner_hz``), so :meth:`ParamStore.controller_params` can never produce a
configuration that fails to load. The flight controller takes the result through
``FlightController.set_params``.

Wire encoding as PX4 (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``): a ``FLOAT`` goes
as the float32 ``param_value``; an ``INT32``'s four bytes are reinterpreted as that float32
(:func:`encode_value`, :func:`decode_value`). Names travel in a 16-byte field, NUL-padded
only if shorter (:func:`wire_name`, :func:`parse_wire_name`).

:func:`save_overlay` / :func:`load_overlay` keep changed values across restarts as a YAML
file shaped like ``config/controller.yaml`` holding only what differs from the base file.

Parameter values are in the units of ``controller.yaml`` (SI, except ``POS_TILT_MAX`` in
degrees like the file's ``tilt_max_deg``).

This module gathers the public names of the four parts: the table
(:mod:`~uam_fc.gcs.param_defs`), the wire encoding (:mod:`~uam_fc.gcs.param_wire`), the store
(:mod:`~uam_fc.gcs.param_store`) and the overlay file (:mod:`~uam_fc.gcs.param_overlay`).
"""

from __future__ import annotations

from .param_defs import PARAM_TABLE, SKIPPED_FIELDS, ParamDef
from .param_overlay import controller_to_dict, load_overlay, save_overlay
from .param_store import ParamStore
from .param_wire import (
    MAV_PARAM_TYPE,
    PARAM_ID_LEN,
    decode_value,
    encode_value,
    parse_wire_name,
    wire_name,
    wire_name_bytes,
)

__all__ = [
    "ParamDef",
    "PARAM_TABLE",
    "SKIPPED_FIELDS",
    "MAV_PARAM_TYPE",
    "PARAM_ID_LEN",
    "ParamStore",
    "encode_value",
    "decode_value",
    "wire_name",
    "wire_name_bytes",
    "parse_wire_name",
    "controller_to_dict",
    "save_overlay",
    "load_overlay",
]
