"""The receive pump (uavnav.link.pump): same messages and answers as a plain UDP link, a receive thread
that keeps up while the caller computes, and no process left behind."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import textwrap
import threading
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from tests.unit.link.test_connection import Peer
from uavnav.link.connection import MavConnection


@pytest.fixture
def peer():
    p = Peer()
    yield p
    p.close()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is gone for our purposes (reaped by Popen.wait in close)
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()[0] != "Z"


def test_a_pumped_udpout_link_works_as_a_plain_one(peer: Peer) -> None:
    with MavConnection.open(peer.url, pump=True, timeout_s=5.0) as conn:
        assert conn.identity is not None and conn.identity.system_id == 1
        pid = conn._transport.pid
        assert _alive(pid)
    assert not _alive(pid)


def test_a_pumped_udpin_link_answers_the_peer_it_heard() -> None:
    port = _free_udp_port()
    conn = MavConnection.open(f"udpin:127.0.0.1:{port}", wait_heartbeat=False, pump=True)
    vehicle = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
    vehicle.mav = mav.MAVLink(vehicle, srcSystem=1, srcComponent=1)
    vehicle.first_byte = False
    pid = conn._transport.pid
    try:
        stop = threading.Event()

        def beat() -> None:
            while not stop.wait(0.05):
                vehicle.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, 3)

        beater = threading.Thread(target=beat, daemon=True)
        beater.start()
        try:
            assert conn.wait_vehicle(5.0).system_id == 1
        finally:
            stop.set()
            beater.join(2)
        # udpin learns its peer from what it receives: through the pump, our heartbeats still go back
        hb = vehicle.recv_match(type="HEARTBEAT", blocking=True, timeout=3.0)
        assert hb is not None and hb.get_srcSystem() == 255
    finally:
        conn.close()
        vehicle.close()
    assert not _alive(pid)


_BLASTER = textwrap.dedent("""
    import socket, sys, time
    from pymavlink.dialects.v20 import ardupilotmega as mav
    port, n, rate = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    m = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [m.system_time_encode(i, 0).pack(m) for i in range(n)]
    print("go", flush=True)
    t0 = time.monotonic()
    sent_at = []
    for i, frame in enumerate(frames):
        s.sendto(frame, ("127.0.0.1", port))
        sent_at.append(time.monotonic())
        delay = t0 + (i + 1) / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    print(" ".join(f"{t:.6f}" for t in sent_at), flush=True)
""")


@pytest.mark.parametrize("pump", [True, False] if os.environ.get("UAVNAV_PUMP_AB") else [True])
def test_the_receive_thread_keeps_up_while_the_caller_computes(pump: bool) -> None:
    """2,000 datagrams/s for 3 s at a link whose caller spins in pure Python meanwhile: when the spin
    ends, no datagram the blaster had sent has waited more than 0.5 s to be handled.

    The loop needs the newest report, so the bound is on the backlog's age, not on a share handled: a
    thread that falls behind its rate lets that age grow with the run, one that keeps up is behind by
    its scheduling delay only (0.01 s here with four busy processes on 2 cores; 0.17 s once on a loaded
    CI machine). Under contention each recvfrom of a plain link hands the GIL back to the caller and
    waits for it again (it handled 72-76 % at load 5.5 on an older machine, all of them on this one;
    ``UAVNAV_PUMP_AB=1`` runs it too)."""
    port = _free_udp_port()
    conn = MavConnection.open(f"udpin:127.0.0.1:{port}", wait_heartbeat=False, pump=pump)
    got: list[int] = []
    conn.subscribe(lambda m: got.append(m.time_unix_usec), ["SYSTEM_TIME"])
    n, rate = 6000, 2000.0
    blaster = subprocess.Popen([sys.executable, "-c", _BLASTER, str(port), str(n), str(rate)],
                               stdout=subprocess.PIPE, text=True)
    try:
        assert blaster.stdout.readline().strip() == "go"
        t0 = time.monotonic()
        x = 0
        while time.monotonic() - t0 < n / rate:
            for i in range(20000):
                x += i
        spin_end = time.monotonic()
        handled = set(got)
        # when each was really sent (CLOCK_MONOTONIC is the same in both processes): on a loaded machine
        # the blaster falls behind its rate, and that is not the receive thread's fault
        sent_at = [float(t) for t in blaster.communicate(timeout=30)[0].split()]
    finally:
        if blaster.poll() is None:
            blaster.kill()
        blaster.wait(10)
        conn.close()
    sent = [i for i, t in enumerate(sent_at) if t <= spin_end]
    assert len(sent) >= 0.5 * n, f"the blaster sent only {len(sent)} of {n} in the spin"
    waiting = [i for i in sent if i not in handled]
    age_s = spin_end - sent_at[waiting[0]] if waiting else 0.0
    assert age_s <= 0.5, (f"{len(sent) - len(waiting)} of {len(sent)} handled during the spin; "
                          f"the oldest unhandled had waited {age_s:.2f} s")
