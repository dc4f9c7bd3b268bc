"""The scenario kept in the browser (app/tab/store.py): debounced saves, the one-shot restore, Reset all."""

from __future__ import annotations

import threading

import pytest

from app.tab.store import STORAGE_KEY, MemoryStorage, ScenarioStore, decode, encode
from tests.helpers import wait_for
from wmr_core import Scenario, simulate


class SlowStorage(MemoryStorage):
    """A browser that answers the read after ``gate`` is set (or raises ``error``)."""

    def __init__(self, text: str | None = None, error: Exception | None = None) -> None:
        super().__init__()
        if text is not None:
            self.items[STORAGE_KEY] = text
        self.gate = threading.Event()
        self.error = error
        self.writes: list[str] = []

    def get_item(self, key: str, timeout: float | None = None) -> str | None:
        self.gate.wait(10)
        if self.error is not None:
            raise self.error
        return super().get_item(key, timeout)

    def set_item(self, key: str, value: str) -> None:
        self.writes.append(value)
        super().set_item(key, value)


def test_encode_decode_round_trip() -> None:
    s = Scenario.model_validate({"controller": {"kind": "tracking", "lam": 3.5}, "duration": 7.0})
    assert decode(encode(s)) == s
    assert decode(None) is None and decode("") is None
    assert decode("{not json") is None  # a bad stored text is dropped, never raised
    assert decode('{"duration": -1}') is None


def test_restore_never_blocks_and_saving_waits_for_it() -> None:
    stored = Scenario(duration=5.0)
    storage = SlowStorage(encode(stored))
    store = ScenarioStore(storage, delay=0.01)
    found: list[Scenario] = []
    thread = store.restore(found.append)  # returns at once, the browser has not answered yet
    assert thread.is_alive() and not store.ready.is_set()
    store.save_later(Scenario())  # the tab's first run: must not overwrite what is being read
    storage.gate.set()
    thread.join(5)
    assert found == [stored] and store.ready.is_set()
    assert storage.writes == []
    store.save_later(Scenario(duration=6.0))
    store.save_later(Scenario(duration=7.0))  # debounced: only the last one is written
    wait_for(lambda: store.saves == 1, 5, "one save")
    assert decode(storage.items[STORAGE_KEY]) == Scenario(duration=7.0)
    store.save_later(Scenario(duration=7.0))
    store.flush()
    assert store.saves == 1  # the browser holds it already
    store.clear()
    assert STORAGE_KEY not in storage.items
    store.close()
    store.save_later(Scenario(duration=8.0))
    store.flush()
    assert STORAGE_KEY not in storage.items  # closed: nothing more


def test_one_saver_thread_serves_a_tab_and_ends_with_it() -> None:
    """A drag's runs each ask for a save: one thread writes them, the newest after the delay, and
    it ends when the store closes (a thread per save cost each run a thread's start)."""
    storage = SlowStorage()
    storage.gate.set()
    store = ScenarioStore(storage, delay=0.05, name="wmr-store-test")
    store.restore(lambda _s: None).join(5)

    def savers() -> list[threading.Thread]:
        return [t for t in threading.enumerate() if t.name == "wmr-store-test-save"]

    for i in range(20):
        store.save_later(Scenario(duration=5.0 + i))
    assert len(savers()) == 1
    wait_for(lambda: store.saves == 1, 5, "the drag's last value saved")
    assert storage.writes == [encode(Scenario(duration=24.0))]
    store.save_later(Scenario(duration=30.0))  # later, the same thread again
    wait_for(lambda: store.saves == 2, 5, "the second save")
    assert len(savers()) == 1
    store.save_later(Scenario(duration=31.0))
    store.close()  # a pending save is dropped, and the saver ends
    wait_for(lambda: not savers(), 5, "the saver to end")
    assert store.saves == 2


@pytest.mark.parametrize("error", [TimeoutError("no answer"), RuntimeError("client left")])
def test_a_browser_that_does_not_answer_keeps_the_start_scenario(error: Exception) -> None:
    storage = SlowStorage(encode(Scenario(duration=5.0)), error=error)
    storage.gate.set()
    store = ScenarioStore(storage, delay=0.01)
    found: list[Scenario] = []
    store.restore(found.append).join(5)
    assert found == [] and store.ready.is_set()


def test_a_session_restores_the_saved_scenario_and_saves_each_good_run(session) -> None:  # type: ignore[no-untyped-def]
    saved = Scenario.model_validate({"duration": 2.0, "controller": {"kind": "tracking", "lam": 4.5}})
    storage = SlowStorage(encode(saved))
    storage.gate.set()
    tab, _ = session(Scenario(duration=2.0), storage=storage, wait=None, simulate_fn=simulate)
    wait_for(lambda: tab.current is not None and tab.current.scenario == saved, 20, "the restored run")
    assert tab.form.scenario() == saved
    tab.form.set(("controller", "lam"), 1.5)
    wait_for(lambda: decode(storage.items.get(STORAGE_KEY)) == tab.form.scenario(), 20, "the save")
    tab.reset_all()
    wait_for(lambda: tab.current is not None and tab.current.scenario == tab.start_scenario, 20, "reset")
    assert tab.form.scenario() == Scenario(duration=2.0)


def test_a_session_edited_before_the_browser_answers_keeps_its_edit(session) -> None:  # type: ignore[no-untyped-def]
    storage = SlowStorage(encode(Scenario(duration=3.0)))
    tab, _ = session(Scenario(duration=2.0), storage=storage, wait=None, simulate_fn=simulate)
    tab.form.set(("controller", "lam"), 2.5)
    storage.gate.set()
    wait_for(lambda: tab.store.ready.is_set(), 10, "the restore")
    assert tab.form.scenario().duration == 2.0 and tab.form.scenario().controller.lam == 2.5
