"""MAVLink 2 message signing, receive side, as the spec has it (https://mavlink.io/en/guide/message_signing.html).

A signed frame ends in 13 bytes: link id (1), timestamp (6, little-endian, 10 µs units since
2015-01-01 00:00 UTC) and the first 6 bytes of SHA-256(secret key + the frame up to and including the
timestamp). A frame is accepted when

1. its signature is right (checked first: nothing from a frame we cannot authenticate is kept), and
2. its timestamp is newer than the last one accepted on its *stream*, the (link id, system id,
   component id) triple, or, for a stream not seen before, no more than a minute behind our own
   timestamp;

and only then is its timestamp stored. pymavlink 2.4.50's ``check_signature`` stores the timestamp before
it compares the signature, so one forged frame with a timestamp in the future locks the right key out of
its stream (issue 15); this replaces it on uavnav's receive path. The stream table is keyed on what is in
the frame, never on where it came from, so a captured frame replayed from another UDP port is as old
as it was. Unsigned frames are accepted only for the few ids in ``accept_unsigned`` (radio modems inject
RADIO_STATUS unsigned; ArduPilot and PX4 accept it too).
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable

SIGNATURE_LEN = 13
EPOCH_UNIX_S = 1420070400  # 2015-01-01 00:00 UTC, the signing timestamp's epoch
NEW_STREAM_WINDOW = 6_000_000  # a new stream may start at most one minute (in 10 µs units) behind us
MAX_STREAMS = 64  # each needs a correctly signed frame; bounded anyway (the C library keeps 16)


def wall_timestamp() -> int:
    """The signing timestamp for now: 10 µs units since 2015-01-01."""
    return int((max(time.time(), EPOCH_UNIX_S) - EPOCH_UNIX_S) * 100_000)


class SignatureVerifier:
    """Checks signed MAVLink 2 frames against one secret key, keeping timestamps per stream."""

    def __init__(self, key: bytes, *, accept_unsigned: frozenset[int] = frozenset(),
                 local_timestamp: Callable[[], int] = wall_timestamp) -> None:
        if len(key) != 32:
            raise ValueError(f"a signing key has 32 bytes, not {len(key)}")
        self.key = key
        self.accept_unsigned = accept_unsigned
        self._local_timestamp = local_timestamp
        self.streams: dict[tuple[int, int, int], int] = {}
        self.highest = 0  # the newest timestamp accepted (our own never goes below it)
        self.accepted = self.bad_signature = self.replayed = self.unsigned_accepted = 0
        self.unsigned_refused = self.too_many_streams = 0

    def timestamp(self) -> int:
        """Our current timestamp: the local clock's, or the newest accepted if that is ahead."""
        return max(self._local_timestamp(), self.highest)

    def check(self, frame: bytes | bytearray) -> bool:
        """Whether a whole MAVLink 2 frame with the signed flag is authentic and new on its stream."""
        if len(frame) < 12 + SIGNATURE_LEN:
            self.bad_signature += 1
            return False
        digest = hashlib.sha256(self.key + bytes(frame[:-6])).digest()[:6]
        if digest != frame[-6:]:
            self.bad_signature += 1
            return False
        stamp = int.from_bytes(frame[-12:-6], "little")
        stream = (frame[-13], frame[5], frame[6])
        last = self.streams.get(stream)
        if last is None:
            if stamp + NEW_STREAM_WINDOW < self.timestamp():
                self.replayed += 1
                return False
            if len(self.streams) >= MAX_STREAMS:
                self.too_many_streams += 1
                return False
        elif stamp <= last:
            self.replayed += 1
            return False
        self.streams[stream] = stamp  # only now: the signature proved the timestamp is the sender's
        self.highest = max(self.highest, stamp)
        self.accepted += 1
        return True

    def allow_unsigned(self, msg_id: int) -> bool:
        """Whether an unsigned frame of ``msg_id`` is let through."""
        ok = msg_id in self.accept_unsigned
        if ok:
            self.unsigned_accepted += 1
        else:
            self.unsigned_refused += 1
        return ok
