"""Reports: the matrix table's columns against the run results, closeness from the firmware's
trace, the figures' data (margin, damage boundary), JUnit read back by two readers, and the
HTML pages of matrix, audit and sweep (self-contained, escaped, with the header).

The expectations are restated here (a speed in mph, the first path, the ratio of the MWA mean to
its threshold, the damage boundary of the calibration) rather than read back from the code under
test."""

from __future__ import annotations

import base64
import json
import re
import xml.etree.ElementTree as ET
from html.parser import HTMLParser

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acu.cli import build_parser, main
from acu.matrix import report
from acu.matrix.run import resolve_calibration, run_matrix
from acu.matrix.spec import load_spec

junitparser = pytest.importorskip("junitparser")

HOSTILE = '<script>alert("$x$ & y")</script>'
SPEC = """
[matrix]
name = "reports"
[[case]]
name = "f30"
pulse = "frontal-30mph"
expected = "must-fire"
[[case]]
name = "u35"
pulse = "underride-35mph"
expected = "must-fire"
[[case]]
name = "f8"
pulse = "frontal-8mph"
expected = "must-not-fire"
[[case]]
name = "ham"
pulse = "hammer"
expected = "must-not-fire"
[[case]]
name = "f12"
pulse = "frontal-12mph"
expected = "may-fire"
[[case]]
name = "o35b"
pulse = "odb40-35mph"
expected = "must-fire"
belt = "belted"
[[case]]
name = "f30-tight"
pulse = "frontal-30mph"
expected = "must-fire"
required_ms = 5.0
[[case]]
name = "gone"
file = "no/such/file.csv"
expected = "must-fire"
optional = true
"""


class Tables(HTMLParser):
    """Every <table> of a page as rows of cell texts; every src/href value."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self.links: list[str] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        self.links += [v for k, v in attrs if k in ("src", "href") and v is not None]
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append(" ".join("".join(self._cell).split()))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def parse(page: str) -> Tables:
    t = Tables()
    t.feed(page)
    return t


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("reports")
    (d / "s.toml").write_text(SPEC)
    # f30-tight is late against its 5 ms: one failed verdict, exit status 1
    assert main(["matrix", str(d / "s.toml"), "--out", str(d / "o")]) == 1
    return d


@pytest.fixture(scope="module")
def data(out):
    return json.loads((out / "o" / "matrix.json").read_text())


@pytest.fixture(scope="module")
def page(out):
    return (out / "o" / "matrix.html").read_text(encoding="utf-8")


def _result(data, name):
    return next(r for r in data["cases"] if r["name"] == name)


def _row(data, name):
    return next(r for r in data["table"] if r["name"] == name)


# ---- the table ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name, mph, belt", [("f30", 30.0, "unbelted"), ("o35b", 35.0, "belted")])
def test_new_columns_match_the_run_results(data, name, mph, belt):
    r, row = _result(data, name), _row(data, name)
    assert row["speed_kmh"] == r["speed_kmh"]
    assert row["speed_mph"] == pytest.approx(mph, abs=0.05)  # the library's speeds are mph
    assert row["speed_mph"] == pytest.approx(r["speed_kmh"] / 1.609344)
    assert row["belt"] == belt == r["belt"]
    fired = [(v["t_ms"], k) for k, v in r["paths"].items() if v["fired"]]
    assert row["first_path"] == min(fired)[1]
    assert row["ttf_ms"] == r["ttf_ms"] and row["ttf_wakeup_ms"] == r["ttf_wakeup_ms"]
    # the traced re-run woke where the matrix run did: TTF = wake-up + TTF from wake-up
    assert row["wakeup_ms"] + row["ttf_wakeup_ms"] == pytest.approx(r["ttf_ms"], abs=1e-9)
    assert row["rttf_ms"] == r["rttf_ms"] and row["margin_ms"] == r["margin_ms"]
    assert row["closeness"] is None and row["trace_agrees"]  # it fired: no "how close"


def test_frontal_30mph_is_decided_by_the_upfront_satellite_first(data):
    assert _row(data, "f30")["first_path"] == "ufs"  # the satellite decides a rigid frontal


def test_html_row_shows_the_columns(data, page):
    table = parse(page).tables[0]
    head = table[0]
    for col in ("speed km/h", "mph", "belt", "first path", "TTF from wake-up ms", "RTTF ms"):
        assert col in head
    cells = dict(zip(head, next(t for t in table[1:] if t[1] == "f30"), strict=True))
    r = _result(data, "f30")
    assert cells["speed km/h"] == f"{r['speed_kmh']:.1f}"
    assert cells["mph"] == f"{r['speed_kmh'] / 1.609344:.1f}"
    assert cells["belt"] == "unbelted" and cells["first path"] == _row(data, "f30")["first_path"]
    assert cells["TTF ms"] == f"{r['ttf_ms']:.1f}"
    assert cells["TTF from wake-up ms"] == f"{r['ttf_wakeup_ms']:.1f}"
    assert cells["RTTF ms"] == f"{r['rttf_ms']:.1f}"
    assert cells["margin ms"] == f"{r['margin_ms']:.2f}"
    tight = dict(zip(head, next(t for t in table[1:] if t[1] == "f30-tight"), strict=True))
    assert tight["required ms"] == "5.0 (matrix)" and tight["verdict"] == "late"


def test_must_not_fire_closeness_is_the_firmware_ratio(data, page):
    """frontal-8mph stays below 80 % of every threshold (the calibration's must-not-fire
    requirement), its closest path the UFS (the crush zone's stop; the MWA, its table doubled
    where the satellite judges, is at 0.3)."""
    c = _row(data, "f8")["closeness"]
    assert c["path"] == "ufs" and 0.5 < c["peak"] < 0.8
    assert c["peak"] == max(v for v in c["paths"].values() if v is not None)
    ham = _row(data, "ham")["closeness"]
    assert ham["peak"] < 0.5  # a hammer blow is nowhere near
    cells = [t for t in parse(page).tables[0] if t[1] == "f8"][0]
    assert any(x.startswith(f"{c['peak']:.2f} ufs at ") for x in cells)


def _traced(name: str, engine: str = "fast", belted: bool = False):
    from firmware_model.runner import run_pulse
    from sensing.calibration import load_calibration
    from sensing.library import library_pulse

    return run_pulse(library_pulse(name), load_calibration(), belted, engine=engine, trace=True)


def test_closeness_restated_on_the_reference_engine_trace():
    """The MWA ratio again, by hand, on the other engine's trace: mean over threshold at the
    samples where a fire was possible."""
    from firmware_model.engine import TRACE_FIELDS

    fast, ref = _traced("frontal-8mph"), _traced("frontal-8mph", "reference")
    col = {n: i for i, n in enumerate(TRACE_FIELDS)}
    tr = ref.trace
    ok = (tr[:, col["awake"]] == 1) & (tr[:, col["armed"]] == 1)
    ok &= (tr[:, col["blocked"]] == 0) & (tr[:, col["valid"]] == 1)
    by_hand = np.max(tr[ok, col["mwa"]] / tr[ok, col["mwa_thr"]])
    c = report.closeness(fast.trace, TRACE_FIELDS, fast.int_calibration, fast.result.t0_index)
    assert c["paths"]["mwa"] == pytest.approx(by_hand, abs=1e-4)
    assert c == report.closeness(ref.trace, TRACE_FIELDS, ref.int_calibration, ref.result.t0_index)
    # the closest is the satellite's window when the crush zone stops, at 35 ms
    assert c["path"] == "ufs" and 30 < c["t_ms"] < 40


@pytest.mark.parametrize("pulse", ["frontal-30mph", "pole-25mph", "frontal-8mph", "pothole"])
def test_ratio_reaches_one_exactly_where_the_path_condition_holds(pulse):
    """A ratio of 1 is the firmware's own comparison: at every awake sample, ratio >= 1 if and
    only if the path's condition (the trace's c_<path>) is true (FEW: the condition implies it;
    its delta-V gate is scaled in, and a soft-then-stiff check is not a ratio)."""
    from firmware_model.engine import TRACE_FIELDS

    run = _traced(pulse)
    col = {n: i for i, n in enumerate(TRACE_FIELDS)}
    rows = run.trace[run.trace[:, col["awake"]] == 1]

    def c(name):
        return rows[:, col[name]].astype(float)

    for name, f in report.RATIOS.items():
        at_one = f(c, run.int_calibration) >= 1.0
        cond = rows[:, col[f"c_{name}"]] == 1
        if name == "few":
            assert not np.any(cond & ~at_one), name
        else:
            assert np.array_equal(at_one, cond), name


# ---- figures' data -----------------------------------------------------------------------------


def test_margin_plot_has_must_fire_cases_only(data):
    from acu.plots import margin_series

    m = margin_series(data["cases"])
    names = {p[2] for s in m["series"] for p in s["points"]}
    must = {r["name"] for r in data["cases"] if r["expected"] == "must-fire"}
    assert names == must and "f12" not in names
    frontal = next(s for s in m["series"] if s["kind"] == "frontal" and s["belt"] == "unbelted")
    assert frontal["joined"] and [p[0] for p in frontal["points"]] == sorted(
        p[0] for p in frontal["points"]
    )
    belted = [s for s in m["series"] if s["belt"] == "belted"]
    assert [p[2] for s in belted for p in s["points"]] == ["o35b"]  # not joined to unbelted


def test_crash_tests_are_not_joined_into_one_series():
    from acu.plots import margin_series

    def r(name, kmh, margin, expected="must-fire"):
        return {
            "name": name,
            "kind": "crash-test",
            "expected": expected,
            "belt": "unbelted",
            "speed_kmh": kmh,
            "margin_ms": margin,
        }

    m = margin_series(
        [
            r("nhtsa-10146-093", 57.1, 1.9),
            r("nhtsa-7292-145", 113.4, 3.0),
            r("x", 90.0, -9.0, "may-fire"),
        ]
    )
    assert sorted(len(s["points"]) for s in m["series"]) == [1, 1]
    assert not any(s["joined"] for s in m["series"])
    assert "x" not in {p[2] for s in m["series"] for p in s["points"]}  # may-fire


def _calibration_file(tmp_path):
    from dataclasses import replace

    from sensing.calibration import Calibration

    cal = Calibration().with_threshold("unbelted", bit_dv_kmh=15.0, bit_bias_g=8.0)
    cal = cal.with_section("safing", replace(cal.safing, bias_g=2.0))
    path = tmp_path / "cal.toml"
    cal.save(path)
    return path


@pytest.fixture()
def quick_dbc(monkeypatch):
    """The physical-ball table of ``acu dbc`` simulates for seconds: the closed form stands in
    (the figure's curves, under test here, do not come from it)."""
    import acu.commands.dbc as dbc
    from sensing.bit import dbc_closed_form

    monkeypatch.setattr(dbc, "damage_boundary_curve", dbc_closed_form)


def test_acu_dbc_plot_draws_the_matrix_figure_curves(tmp_path, capsys, monkeypatch, quick_dbc):
    import acu.plots
    from acu.matrix.spec import spec_from_dict
    from sensing.calibration import load_calibration

    path = _calibration_file(tmp_path)
    cal = load_calibration(path)
    drawn = []
    real = acu.plots.plot_dbc
    monkeypatch.setattr(acu.plots, "plot_dbc", lambda d, p, **k: (drawn.append(d), real(d, p, **k)))
    png_path = tmp_path / "dbc.png"
    assert main(["dbc", "--calibration", str(path), "--plot", str(png_path), "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    # the matrix report's figure for the same calibration
    spec = spec_from_dict(
        {"case": [{"name": "f", "pulse": "frontal-30mph", "expected": "must-fire"}]}
    )
    results = run_matrix(spec, cal)
    details = report.case_details(spec, cal, results)
    figure = report.matrix_figures(spec, cal, results, details)["dbc"]["data"]
    assert shown["figure"] == figure == drawn[0] == report.dbc_figure_data(cal)
    crash = figure["curves"][0]
    assert crash["bias_g"] == 8.0 and crash["dv_cal_kmh"] == pytest.approx(15.0)
    # the boundary restated: dV = dV_cal A / (A - bias), at every level
    a = np.array(crash["levels_g"])
    assert np.allclose(crash["dv_kmh"], 15.0 * a / (a - 8.0))
    assert figure["curves"][1]["bias_g"] == 2.0
    assert png_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_acu_dbc_explicit_options_override_the_calibration(tmp_path, capsys, quick_dbc):
    path = _calibration_file(tmp_path)
    assert main(["dbc", "--calibration", str(path), "--bias-g", "9.5", "--json"]) == 0
    crash = json.loads(capsys.readouterr().out)["figure"]["curves"][0]
    assert crash["bias_g"] == 9.5 and crash["dv_cal_kmh"] == pytest.approx(15.0)
    with pytest.raises(SystemExit) as e:
        main(["dbc", "--bias-g", "nan"])
    assert e.value.code == 2


def test_acu_dbc_default_is_the_shipped_calibration(capsys, quick_dbc):
    from sensing.calibration import load_calibration

    assert main(["dbc", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["figure"] == report.dbc_figure_data(load_calibration())
    assert shown["calibration_sha256"] == load_calibration().sha256()


# ---- JUnit -------------------------------------------------------------------------------------


def _meta(**kw):
    meta = {
        "tool": "acu",
        "tool_version": "9.9.9",
        "matrix": "m",
        "mode": "fast-engine",
        "calibration": "default",
        "calibration_sha256": "ab" * 32,
        "algorithm_versions": {"mwa": "1.0", "sts": "1.0"},
        "generated_utc": "2026-01-01T00:00:00Z",
        "skipped": [],
    }
    return meta | kw


def _case(name, verdict="pass", expected="must-fire", kind="frontal"):
    return {
        "name": name,
        "kind": kind,
        "expected": expected,
        "deployed": verdict != "missed",
        "ttf_ms": None if verdict == "missed" else 14.0,
        "required_ms": 12.0,
        "margin_ms": None if verdict == "missed" else -2.0,
        "verdict": verdict,
    }


def _read_both(text: str):
    root = ET.fromstring(text.encode("utf-8"))
    suite = junitparser.JUnitXml.fromstring(text.encode("utf-8"))
    if isinstance(suite, junitparser.JUnitXml):
        suite = next(iter(suite))
    return root, suite


def test_junit_from_the_matrix_run(out, data):
    text = (out / "o" / "junit.xml").read_text(encoding="utf-8")
    root, suite = _read_both(text)
    assert suite.tests == len(data["cases"]) + 1 and suite.failures == 1 and suite.skipped == 1
    props = {p.name: p.value for p in suite.properties()}
    assert props["tool_version"] == data["meta"]["tool_version"]
    assert props["calibration_sha256"] == data["meta"]["calibration_sha256"]
    assert props["algorithm_version.sts"] == data["meta"]["algorithm_versions"]["sts"]
    cases = {c.name: c for c in suite}
    (failure,) = cases["f30-tight"].result
    assert isinstance(failure, junitparser.Failure) and failure.type == "late"
    assert "late" in failure.message and "required 5.0 ms" in failure.message
    (skip,) = cases["gone"].result
    assert isinstance(skip, junitparser.Skipped) and "not found" in skip.message
    assert cases["f30"].is_passed and "TTF" in cases["f30"].system_out
    assert root.find("testcase[@name='gone']/skipped") is not None


def test_junit_hostile_names_are_escaped():
    name = 'a"b<c&d>\x01e\x1bf\tg'
    text = report.junit(
        _meta(matrix='x"<&', skipped=[f"{name}: x.csv not found (optional case skipped)"]),
        [_case(name, "late"), _case("ok")],
    )
    root, suite = _read_both(text)
    names = [c.name for c in suite]
    assert names == [report.xml_text(name), "ok", report.xml_text(name)]
    assert report.xml_text(name) == 'a"b<c&d>\\x01e\\x1bf\tg'  # only what XML cannot hold
    assert root.get("name") == 'acu-matrix-x"<&'
    assert list(suite)[0].result[0].message.startswith("late: ")


NAMES = st.text(
    alphabet=st.one_of(
        st.characters(codec="utf-8"),
        st.sampled_from("\"<>&'\ud800\udfff\x00\x01\x08\x0b\x0c\x1b\x7f\t\n\r\ufffe\uffff"),
    ),
    min_size=1,
    max_size=40,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(names=st.lists(NAMES, min_size=1, max_size=4), kind=NAMES, verdicts=st.data())
def test_prop_junit_is_valid_xml_for_any_name(names, kind, verdicts):
    vs = [verdicts.draw(st.sampled_from(["pass", "late", "missed", "may-fire"])) for _ in names]
    results = [_case(n, v, kind=kind) for n, v in zip(names, vs, strict=True)]
    text = report.junit(_meta(matrix=names[0], skipped=[f"{names[-1]}: f not found"]), results)
    root, suite = _read_both(text)
    cases = list(suite)
    want = [report.xml_text(n) for n in names] + [report.xml_text(names[-1].partition(": ")[0])]
    assert [c.name for c in cases] == want
    assert all(c.classname == report.xml_text(kind) for c in cases[:-1])
    assert suite.failures == sum(v in ("late", "missed") for v in vs)
    assert suite.skipped == 1 and isinstance(cases[-1].result[0], junitparser.Skipped)
    for n in names:  # a name XML can hold comes back exactly
        if not re.search("[^\t\n\r\u0020-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]", n):
            assert report.xml_text(n) == n
    assert root.tag == "testsuite"


# ---- HTML pages ----------------------------------------------------------------------------


def _self_contained(page: str, meta: dict) -> Tables:
    assert page.startswith("<!doctype html>")
    assert '<meta charset="utf-8">' in page
    assert "http://" not in page and "https://" not in page
    t = parse(page)
    for link in t.links:
        assert link.startswith(("data:image/png;base64,", "#")), link[:60]
    for uri in (x for x in t.links if x.startswith("data:")):
        png = base64.b64decode(uri.split(",", 1)[1])
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and b"matplotlib.org" not in png
    head = page.split("</header>")[0]
    assert meta["tool_version"] in head and meta["calibration_sha256"] in head
    assert meta["calibration"] in head
    for part, version in meta["algorithm_versions"].items():
        assert f"{part} {version}" in head
    return t


def test_matrix_page_is_self_contained_with_one_figure_per_case(data, page):
    t = _self_contained(page, data["meta"])
    images = [x for x in t.links if x.startswith("data:")]
    assert len(images) == len(data["cases"]) + 2  # every case, the margin, the DBC
    # the DBC's numbered points are listed by name, numbered as the table
    dbc_table = next(tb for tb in t.tables if tb[0][:2] == ["#", "case"] and len(tb[0]) == 5)
    assert [row[1] for row in dbc_table[1:]] == [r["name"] for r in data["cases"]]


def test_autoescape_makes_a_script_name_text(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(
        f"[matrix]\nname = '{HOSTILE}'\n[[case]]\nname = '{HOSTILE}'\n"
        "pulse = 'hammer'\nexpected = 'must-not-fire'\n"
    )
    assert main(["matrix", str(spec), "--out", str(tmp_path / "o")]) == 0
    page = (tmp_path / "o" / "matrix.html").read_text(encoding="utf-8")
    assert "<script" not in page
    assert "&lt;script&gt;alert(&#34;$x$ &amp; y&#34;)&lt;/script&gt;" in page
    root, suite = _read_both((tmp_path / "o" / "junit.xml").read_text(encoding="utf-8"))
    assert [c.name for c in suite] == [HOSTILE]


def test_render_escapes_every_value():
    meta = _meta(matrix="<b>m</b>", calibration="<i>c</i>")
    page = report.render(
        "audit.html.j2",
        meta,
        audit={
            "deployments": [],
            "margin_distribution_ms": None,
            "first_path_counts": {},
            "failed": ["<s>x</s>"],
            "failed_not_deployed": [
                {"case": "<s>x</s>", "expected": "must-fire", "verdict": "missed"}
            ],
        },
        figure=None,
        title="<t>",
    )
    assert "<b>" not in page and "<i>" not in page and "&lt;b&gt;m&lt;/b&gt;" in page
    assert "<s>" not in page and "FAILED: &lt;s&gt;x&lt;/s&gt;" in page


@pytest.fixture(scope="module")
def small_spec(tmp_path_factory):
    d = tmp_path_factory.mktemp("small")
    (d / "s.toml").write_text(
        '[matrix]\nname = "small"\n'
        '[[case]]\nname = "f30"\npulse = "frontal-30mph"\nexpected = "must-fire"\n'
        '[[case]]\nname = "f8"\npulse = "frontal-8mph"\nexpected = "must-not-fire"\n'
    )
    return d / "s.toml"


def test_audit_writes_html(small_spec, tmp_path):
    assert main(["audit", str(small_spec), "--out", str(tmp_path)]) == 0
    a = json.loads((tmp_path / "audit.json").read_text())
    page = (tmp_path / "audit.html").read_text(encoding="utf-8")
    t = _self_contained(page, a["meta"])
    assert sum(x.startswith("data:") for x in t.links) == 1
    rows = {r[0]: r for r in t.tables[0][1:]}
    assert set(rows) == {"f30"} and rows["f30"][9] == "ufs"  # f8 did not deploy


def test_sweep_writes_html(small_spec, tmp_path):
    assert main(["sweep", str(small_spec), "--samples", "2", "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "sweep.json").read_text())
    page = (tmp_path / "sweep.html").read_text(encoding="utf-8")
    t = _self_contained(page, s["meta"])
    assert sum(x.startswith("data:") for x in t.links) == 2  # fire probability, margins
    rows = {r[0]: r for r in t.tables[0][1:]}
    assert set(rows) == {"f30", "f8"}
    summ = {x["case"]: x for x in s["summary"]}
    assert rows["f30"][4] == f"{summ['f30']['fire_probability']:.2f}"


# ---- help texts --------------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["dbc", "audit", "sweep"])
def test_every_option_says_its_default(command):
    import argparse

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    p = sub.choices[command]
    for a in p._actions:
        if isinstance(a, argparse._HelpAction):
            continue
        text = (a.help or "") % {"default": a.default, "prog": p.prog}
        assert "default" in text or "required" in text, (command, a.option_strings or a.dest)
        if a.default not in (None, False) and "%(default)" in (a.help or ""):
            assert str(a.default) in text


def test_matrix_report_draws_one_png_per_case(tmp_path):
    """One figure per case, in order, each a PNG data URI (the drawing time is measured in
    bench/report_render.py, not asserted here: a timed test fails on a stalled host)."""
    import base64

    spec = load_spec()
    cal = resolve_calibration(spec, None)
    results = run_matrix(spec, cal)[:6]
    details = report.case_details(spec, cal, results)
    figs = report.matrix_figures(spec, cal, results, details)
    assert len(figs["cases"]) == len(results)
    for uri in figs["cases"]:
        head, _, b64 = uri.partition(",")
        assert head == "data:image/png;base64"
        assert base64.b64decode(b64)[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_fire_the_central_only_fallback_decided_says_so_in_every_report(tmp_path, capsys):
    """A crash-test file with only a central channel is decided by the fallback calibration
    (it fires the 8 mph multi-mass small car, which the module with its satellite keeps
    quiet): its deployed cell reads "yes (central-only fallback)" in the HTML, Markdown and
    JUnit reports, the JSON says ``fallback_decided``, the console marks the row and adds the
    note; a library case with its satellite reads plain "yes"."""
    from sensing.library import library_pulse
    from sensing.multimass_library import multimass_pulse

    def central_csv(name, pulse):
        x = pulse.accel_g[pulse.channel_names.index("x")]
        t = (np.arange(x.size) - pulse.t0_index) / pulse.fs_hz
        rows = "\n".join(f"{a!r},{b!r}" for a, b in zip(t.tolist(), x.tolist(), strict=True))
        (tmp_path / name).write_text("time_s,accel_x_g\n" + rows + "\n")
        return (tmp_path / name).as_posix()

    spec = tmp_path / "s.toml"
    spec.write_text(
        '[matrix]\nname = "fallback"\n'
        f'[[case]]\nname = "mm8-file"\nfile = "{central_csv("mm8.csv", multimass_pulse("mm-small-car-8mph"))}"\n'
        'expected = "must-not-fire"\n'
        f'[[case]]\nname = "f35-file"\nfile = "{central_csv("f35.csv", library_pulse("frontal-35mph"))}"\n'
        'expected = "must-fire"\n'
        '[[case]]\nname = "f30"\npulse = "frontal-30mph"\nexpected = "must-fire"\n'
    )  # fmt: skip
    o = tmp_path / "o"
    assert main(["matrix", str(spec), "--out", str(o), "--no-figures"]) == 1  # mm8 fires
    console = capsys.readouterr().out
    lines = {ln.split()[0]: ln for ln in console.splitlines() if ln.split()}
    assert lines["mm8-file"].endswith("(fired by the central-only fallback)")
    assert lines["f35-file"].endswith("(fired by the central-only fallback)")
    assert "fallback" not in lines["f30"]
    assert "note: fired by the central-only fallback: the first stage fired" in console
    data = json.loads((o / "matrix.json").read_text())
    want = {"mm8-file": True, "f35-file": True, "f30": False}
    assert {r["name"]: r["fallback_decided"] for r in data["cases"]} == want
    assert {r["name"]: r["fallback_decided"] for r in data["table"]} == want
    assert {r["name"]: r["deployed"] for r in data["cases"]} == dict.fromkeys(want, True)
    cell = {True: "yes (central-only fallback)", False: "yes"}
    t = parse((o / "matrix.html").read_text(encoding="utf-8"))
    head = t.tables[0][0]
    html = {r[head.index("case")]: r[head.index("deployed")] for r in t.tables[0][1:]}
    assert html == {n: cell[v] for n, v in want.items()}
    # margins to 0.01 ms as in the console and Markdown (helper 32: 2.15 against 2.21 read 2.2
    # and 2.2 in the HTML alone)
    margins = {r[head.index("case")]: r[head.index("margin ms")] for r in t.tables[0][1:]}
    case = next(c for c in data["cases"] if c["name"] == "f30")
    assert margins["f30"] == f"{case['margin_ms']:.2f}"
    md = (o / "matrix.md").read_text()
    for name, v in want.items():
        row = next(ln for ln in md.splitlines() if ln.startswith(f"| {name} |"))
        assert row.split(" | ")[6] == cell[v], row
    assert "Deployed yes (central-only fallback): the first stage fired" in md
    junit = (o / "junit.xml").read_text()
    for name, v in want.items():
        case = ET.fromstring(junit).find(f"testcase[@name='{name}']")
        assert f"deployed {cell[v]}, " in ET.tostring(case, encoding="unicode"), name
    assert main(["matrix", str(spec), "--json"]) == 1
    cases = json.loads(capsys.readouterr().out)["cases"]
    assert {c["name"]: c["fallback_decided"] for c in cases} == want


def test_the_margin_figure_has_a_panel_per_crash_mode():
    """Helper 32: rollover margins of 200-420 ms on the frontal ones' axis squashed every
    frontal margin (0-30 ms) to a line; each crash mode has its own panel and scale."""
    import struct

    from acu.plots import crash_mode, margin_figure, margin_series

    def r(name, kind, kmh, margin):
        return {
            "name": name,
            "kind": kind,
            "expected": "must-fire",
            "belt": "unbelted",
            "speed_kmh": kmh,
            "margin_ms": margin,
        }

    assert [crash_mode(k) for k in ("frontal", "side/mdb", "rollover/soil", "crash-test")] == [
        "frontal",
        "side",
        "rollover",
        "frontal",
    ]
    frontal = [r("f30", "frontal", 48.3, 12.3), r("f35", "frontal", 56.3, 10.2)]
    both = frontal + [r("s54", "side/mdb", 54.0, 4.8), r("soil", "rollover/soil", 32.0, 383.0)]
    m = margin_series(both)
    assert {s["mode"] for s in m["series"]} == {"frontal", "side", "rollover"}

    def height(png: bytes) -> int:
        return struct.unpack(">I", png[20:24])[0]  # the IHDR's height

    one, three = margin_figure(margin_series(frontal)), margin_figure(m)
    assert height(three) > 2 * height(one)  # three panels of about one's height each


def test_a_case_figure_reaches_a_fire_after_300_ms():
    """Helper 32: roll-soil-32kmh's figure ended at 300 ms, before its fire at 355 ms."""
    from acu.plots import _events_window

    t = np.arange(0.0, 900.0, 0.5)
    kin = {"t_ms": t, "d_mm": np.zeros_like(t), "d_line": 55.0}
    assert _events_window(kin, [None, 355.0, 738.7]) >= 738.7
    # a frontal case whose occupant reaches 127 mm late keeps the 300 ms edge
    late = {"t_ms": t, "d_mm": np.where(t > 400.0, 200.0, 0.0)}
    assert _events_window(late, [5.0, 20.0, 30.0]) == 300.0


@pytest.mark.parametrize(
    ("v", "shown"), [(8.25, "8.25"), (10.0, "10.0"), (8.5, "8.5"), (25 / 3, "8.333"), (None, "-")]
)
def test_a_sample_time_prints_with_the_decimals_it_has(v, shown):
    from acu.outputs import sample_time

    assert sample_time(v) == shown


def test_a_4_khz_module_s_times_print_as_its_json_has_them(tmp_path, capsys):
    """A 4 kHz module fires frontal-30mph 8.25 ms after its wake-up: one decimal printed 8.2
    in the text, the Markdown and the JUnit beside the JSON's 8.25 (helper 40)."""
    from tests.calibrations import calibration_at

    cal = str(calibration_at(tmp_path, 4000.0))
    assert main(["run", "frontal-30mph", "--calibration", cal, "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert main(["run", "frontal-30mph", "--calibration", cal]) == 0
    text = capsys.readouterr().out
    assert (r["ttf_ms"], r["ttf_wakeup_ms"], r["wakeup_ms"]) == (10.0, 8.25, 1.75)
    assert "first stage 10.0 ms from time zero, 8.25 ms from wake-up" in text
    assert "wake-up at 1.75 ms" in text
