"""The lab's test and benchmark harness: what drives a real lab from outside, shared by ``tests/``,
``bench/`` and ``scripts/``. :mod:`labharness.viser_ws` is a websocket client that speaks viser
1.1.1's protocol and models what a browser would show (the tests and benchmarks that need many
tabs and no browser); :mod:`labharness.browser` launches Debian's headless Chromium with one list
of flags (the browser tests, the README screenshot); :mod:`labharness.lab_process` serves the real
``LabServer`` in a process of its own and writes its counts, viser's buffer sizes included, to a
file (``python -m labharness.lab_process``); :mod:`labharness.netns` makes a network namespace
whose loopback is a rate-limited shared link; :mod:`labharness.wait` is the one poll-until-a-deadline
wait (sync and async). It imports ``app`` only where it starts a lab, never ``tests`` or ``bench``.
"""
