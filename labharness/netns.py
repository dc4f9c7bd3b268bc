"""A network namespace of its own whose loopback is a rate-limited shared link.

The shared-link benchmark (``bench/bench_shared_link.py``) runs the lab and its clients inside
such a namespace, so every byte between them crosses one token-bucket qdisc on ``lo``: a model
of a classroom's link that all students share, in both directions (requests, answers and TCP
acknowledgements queue in the same bucket, as on half-duplex Wi-Fi). Traffic stays on
127.0.0.1 inside the namespace; nothing leaves the machine.

Why the MTU is set to 1500: loopback's default MTU is 64 KiB, and a ``tbf`` qdisc drops every
packet larger than its bucket for ever, so a 64 KiB segment against a smaller burst stalls the
link. With 1500-byte packets the bucket (256 kbit by default here) always holds several.

Everything here needs root (``CAP_NET_ADMIN``) and iproute2's ``ip`` and ``tc``;
:func:`unavailable` says in one line why it cannot run, or returns None.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
from collections.abc import Iterator

from labharness.wait import wait_for

__all__ = [
    "NetNamespace",
    "lo_counters_here",
    "netns_exec_prefix",
    "parse_qdisc_sent",
    "qdisc_drops_here",
    "set_rate_here",
    "unavailable",
]

#: The token bucket's depth and the longest a packet may wait in it (the issue's figures).
DEFAULT_BURST = "256kb"
DEFAULT_LATENCY = "1s"


def unavailable() -> str | None:
    """Why a namespace with a rate-limited loopback cannot be made here (one line), or None."""
    if os.name != "posix" or not hasattr(os, "geteuid"):
        return "needs Linux network namespaces"
    if os.geteuid() != 0:
        return "needs root (ip netns and tc need CAP_NET_ADMIN); run it as root"
    for tool in ("ip", "tc"):
        if shutil.which(tool) is None:
            return f"needs iproute2's '{tool}' on PATH (Debian: apt-get install iproute2)"
    return None


def _run(cmd: list[str], *, check: bool = True, timeout: float = 20.0) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    if check and proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.strip() or proc.stdout.strip()}")
    return proc


def netns_exec_prefix(name: str) -> list[str]:
    """The command prefix that runs a program inside namespace ``name``."""
    return ["ip", "netns", "exec", name]


def parse_qdisc_sent(text: str) -> tuple[int, int]:
    """(bytes, packets) from ``tc -s qdisc show dev lo``'s first ``Sent N bytes M pkt`` line."""
    m = re.search(r"Sent (\d+) bytes (\d+) pkt", text)
    if m is None:
        raise ValueError(f"no 'Sent N bytes M pkt' in tc output: {text[:200]!r}")
    return int(m.group(1)), int(m.group(2))


def parse_qdisc_drops(text: str) -> int:
    """Packets the root qdisc dropped (``dropped N``), 0 when tc does not say."""
    m = re.search(r"dropped (\d+)", text)
    return int(m.group(1)) if m else 0


class NetNamespace:
    """One named network namespace with ``lo`` up at MTU 1500; removed by :meth:`remove`.

    Use it as a context manager: the namespace is removed on the way out, also after Ctrl+C
    (KeyboardInterrupt) and SIGTERM (turned into KeyboardInterrupt while it is open), and every
    process still inside it (only ever this benchmark's own) is ended first.

    ``tc`` commands are run inside the namespace from outside (``ip netns exec``); a process that
    already runs inside it may call :func:`set_rate_here` instead.
    """

    def __init__(self, name: str | None = None) -> None:
        self.name = name or f"wmr-shl-{os.getpid()}"
        self.created = False

    # -- life --------------------------------------------------------------------------------
    def create(self) -> NetNamespace:
        _run(["ip", "netns", "add", self.name])
        self.created = True
        _run([*netns_exec_prefix(self.name), "ip", "link", "set", "lo", "mtu", "1500", "up"])
        return self

    def pids(self) -> list[int]:
        """Processes inside the namespace (``ip netns pids``)."""
        proc = _run(["ip", "netns", "pids", self.name], check=False)
        return [int(x) for x in proc.stdout.split() if x.isdigit()]

    def remove(self, grace_s: float = 10.0) -> None:
        """End the processes left inside (SIGTERM, then SIGKILL after ``grace_s``), delete it."""
        if not self.created:
            return
        left = self.pids()
        for pid in left:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGTERM)
        if left:
            wait_for(lambda: not self.pids(), grace_s, "the processes inside to end", 0.1, fail=False)
        for pid in self.pids() if left else []:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        _run(["ip", "netns", "del", self.name], check=False)
        self.created = False

    def exists(self) -> bool:
        proc = _run(["ip", "netns", "list"], check=False)
        return any(line.split()[0] == self.name for line in proc.stdout.splitlines() if line.strip())

    def __enter__(self) -> NetNamespace:
        self._old_term = signal.getsignal(signal.SIGTERM)

        def on_term(_signum: int, _frame: object) -> None:
            raise KeyboardInterrupt("SIGTERM")

        signal.signal(signal.SIGTERM, on_term)
        try:
            return self.create()
        except BaseException:
            self.remove()
            signal.signal(signal.SIGTERM, self._old_term)
            raise

    def __exit__(self, *exc: object) -> None:
        try:
            self.remove()
        finally:
            signal.signal(signal.SIGTERM, self._old_term)

    # -- the link ----------------------------------------------------------------------------
    def tc(self, *args: str, check: bool = True) -> str:
        return _run([*netns_exec_prefix(self.name), "tc", *args], check=check).stdout

    def set_rate(self, mbit: float | None) -> None:
        """Cap ``lo`` at ``mbit`` Mbit/s with a token bucket; None removes the cap."""
        set_rate_here(mbit, prefix=netns_exec_prefix(self.name))

    def sent(self) -> tuple[int, int]:
        return parse_qdisc_sent(self.tc("-s", "qdisc", "show", "dev", "lo"))


def set_rate_here(mbit: float | None, *, prefix: list[str] | None = None) -> None:
    """Cap this namespace's ``lo`` (or, with ``prefix``, another's) at ``mbit`` Mbit/s.

    The root qdisc is replaced (``tc qdisc replace``), so rates can follow one another in one
    run; None puts back loopback's default (no queueing discipline: uncapped)."""
    pre = list(prefix or [])
    if mbit is None:
        _run([*pre, "tc", "qdisc", "del", "dev", "lo", "root"], check=False)
        return
    if not mbit > 0:
        raise ValueError(f"rate: {mbit} Mbit/s; allowed: a number > 0")
    _run(
        [
            *pre,
            *("tc", "qdisc", "replace", "dev", "lo", "root", "tbf"),
            *("rate", f"{mbit:g}mbit", "burst", DEFAULT_BURST, "latency", DEFAULT_LATENCY),
        ]
    )


def lo_counters_here() -> tuple[int, int]:
    """(bytes, packets) this namespace's ``lo`` has sent so far (``/proc/self/net/dev``).

    Every packet between two local sockets crosses ``lo`` once, so the difference over a time
    window is what the shared link carried, headers and acknowledgements included (with or
    without a qdisc: loopback's default ``noqueue`` counts nothing in ``tc -s``)."""
    with open("/proc/self/net/dev") as f:
        for line in f:
            name, _, rest = line.partition(":")
            if name.strip() == "lo":
                fields = rest.split()
                return int(fields[8]), int(fields[9])  # transmit bytes, packets
    raise RuntimeError("no 'lo' in /proc/self/net/dev")


def qdisc_drops_here() -> int:
    """Packets this namespace's ``lo`` root qdisc dropped so far (0 without a qdisc)."""
    return parse_qdisc_drops(_run(["tc", "-s", "qdisc", "show", "dev", "lo"]).stdout)


@contextlib.contextmanager
def namespace(name: str | None = None) -> Iterator[NetNamespace]:
    """``with namespace() as ns:`` -- a :class:`NetNamespace`, always removed afterwards."""
    with NetNamespace(name) as ns:
        yield ns
