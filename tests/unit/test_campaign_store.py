"""The SQLite store: one row per simulation, hashes of full inputs, WAL, transactions."""

from __future__ import annotations

import sqlite3

from demcal.campaign.store import Store, canonical, input_hash


def test_hash_is_canonical_and_covers_every_input():
    a = {"plate": "steel", "seed": 1, "pairs": {"x.e": 0.1 + 0.2, "y.f": 0.5}}
    b = {"pairs": {"y.f": 0.5, "x.e": 0.3}, "seed": 1, "plate": "steel"}
    assert canonical(a) == canonical(b) and input_hash(a) == input_hash(b)
    for change in ({"seed": 2}, {"plate": "rubber"}, {"pairs": {"x.e": 0.3, "y.f": 0.51}}):
        assert input_hash({**b, **change}) != input_hash(b)


def test_rows_states_and_wal(tmp_path):
    p = tmp_path / "s.sqlite"
    st = Store(p)
    kw = dict(stage="screening-steel", design_point="pb1", replicate=0, seed=7, test="t",
              plate="steel", parameters={"a.b": 1.0}, inputs={"x": 1}, engine_version="e1")
    st.mark_running("h1", **kw)
    assert st.get("h1").status == "running"
    st.finish("h1", {"status": "failed", "error": "boom", "wall_s": 0.1})
    assert st.get("h1").status == "failed" and st.get("h1").error == "boom"
    st.mark_running("h1", **kw)  # a retry clears the error
    st.finish("h1", {"status": "done", "responses": {"angle": 30.0}, "wall_s": 0.2})
    r = st.get("h1")
    assert r.status == "done" and r.responses == {"angle": 30.0} and r.error is None
    st.mark_running("h1", **kw)  # a done run is never reset
    assert st.get("h1").status == "done"
    assert st.con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    # another connection (another process) sees committed rows at once
    other = sqlite3.connect(p)
    assert other.execute("SELECT status, attempts FROM runs").fetchall() == [("done", 2)]
    inv = st.begin_invocation("s", "quick")
    st.end_invocation(inv, "done", 1, 0, 0)
    assert st.invocations()[0]["status"] == "done"
