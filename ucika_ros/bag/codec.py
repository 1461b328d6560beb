"""CDR encoding and decoding from the installed message definitions, without rclpy."""

from __future__ import annotations

import functools
from typing import Any, Callable

from ucika_ros.bag.typedefs import normalize_type, type_info

__all__ = ["encoder", "decoder", "encode", "decode"]


@functools.lru_cache(maxsize=None)
def encoder(type_name: str) -> Callable[[Any], bytes]:
    """Object or dict (missing fields take their defaults) -> CDR bytes."""
    from mcap_ros2._dynamic import serialize_dynamic

    name = normalize_type(type_name)
    return serialize_dynamic(name, type_info(name).definition)[name]


@functools.lru_cache(maxsize=None)
def decoder(type_name: str) -> Callable[[bytes], Any]:
    from mcap_ros2._dynamic import generate_dynamic

    name = normalize_type(type_name)
    return generate_dynamic(name, type_info(name).definition)[name]


def encode(type_name: str, value: Any) -> bytes:
    return encoder(type_name)(value)


def decode(type_name: str, data: bytes) -> Any:
    return decoder(type_name)(data)
