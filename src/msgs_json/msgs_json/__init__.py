"""The pipeline's message contracts: JSON documents in std_msgs/String with JSON Schemas.

The pure part (schemas, :func:`encode`/:func:`decode`, array packing) imports no ROS; the
ROS helpers shared by the nodes (QoS, diagnostics, ``main``) are in the ``ros_common``
package; MCAP recording and replay too.
"""

from msgs_json.codec import (
    DEFAULT_MAX_BYTES,
    READ_VERSIONS,
    SCHEMA_VERSIONS,
    MessageError,
    decode,
    encode,
    one_level,
    pack_array,
    schema,
    time_from_json,
    time_to_json,
    unpack_array,
    valid_times_of,
)

__all__ = ['DEFAULT_MAX_BYTES', 'READ_VERSIONS', 'SCHEMA_VERSIONS', 'MessageError', 'decode',
           'encode', 'one_level', 'pack_array', 'schema', 'time_from_json', 'time_to_json',
           'unpack_array', 'valid_times_of']
