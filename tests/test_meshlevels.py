"""validation.meshlevels: the figures of a checkMesh log and clear errors without one.

The log below is an excerpt of OpenFOAM v1912's checkMesh on the bend (h = 1.6e-4 m);
the end-to-end tests (test_bend, test_collector) parse the logs of freshly solved cases.
"""

from __future__ import annotations

import pytest

from cfpd_foam.validation.meshlevels import checkmesh_quality, level_size

LOG = """Mesh stats
    points:           15545
    faces:            159727
    cells:            76121
Checking geometry...
    Max aspect ratio = 7.91931391893 OK.
    Mesh non-orthogonality Max: 70.2352965656 average: 21.1614122865
   *Number of severely non-orthogonal (> 70 degrees) faces: 1.
    Max skewness = 0.932153944723 OK.
Mesh OK.
"""


def test_checkmesh_figures(tmp_path):
    (tmp_path / "log.checkMesh").write_text(LOG)
    q = checkmesh_quality(tmp_path)
    assert (q.cells, q.points, q.severe_non_orth_faces) == (76121, 15545, 1)
    assert q.max_non_orth_deg == pytest.approx(70.2352965656)
    assert q.mean_non_orth_deg == pytest.approx(21.1614122865)
    assert q.max_skewness == pytest.approx(0.932153944723)
    assert q.max_aspect_ratio == pytest.approx(7.91931391893)


def test_missing_or_incomplete_logs_name_the_file(tmp_path):
    with pytest.raises(ValueError, match=r"log\.checkMesh.*run .*Allrun"):
        checkmesh_quality(tmp_path)
    (tmp_path / "log.checkMesh").write_text(LOG.replace("Max skewness", "skew"))
    with pytest.raises(ValueError, match=r"log\.checkMesh.*max_skewness"):
        checkmesh_quality(tmp_path)
    with pytest.raises(ValueError, match=r"log\.summary.*Allrun"):
        level_size(tmp_path, "h")
    (tmp_path / "log.summary").write_text("case=bend\nh=1.6e-4\n")
    assert level_size(tmp_path, "h") == 1.6e-4
    with pytest.raises(ValueError, match=r"log\.summary: no numeric entry 'hs'"):
        level_size(tmp_path, "hs")


def test_merge_level_files(tmp_path):
    import json

    from cfpd_foam.validation.meshlevels import merge_level_files

    a, b, c = (tmp_path / f"{k}.json" for k in "abc")
    a.write_text(json.dumps({"n": 10, "levels": [{"h_m": 1e-4}]}))
    b.write_text(json.dumps({"n": 10, "levels": [{"h_m": 2e-4}, {"h_m": 1.5e-4}]}))
    m = merge_level_files([a, b], ["n"], "h_m")
    assert [lv["h_m"] for lv in m["levels"]] == [2e-4, 1.5e-4, 1e-4]     # coarse first
    c.write_text(json.dumps({"n": 20, "levels": []}))
    with pytest.raises(ValueError, match=r"c\.json: 'n' = 20 differs"):
        merge_level_files([a, c], ["n"], "h_m")
    c.write_text("{}")
    with pytest.raises(ValueError, match=r"c\.json: not the JSON file of a --levels run"):
        merge_level_files([a, c], ["n"], "h_m")


def test_output_stem_keeps_its_dots(tmp_path):
    """``--out run_0.1`` writes run_0.1.csv: a Stk or size in the stem is not taken for an
    extension (with_suffix would write run_0.csv and runs would overwrite each other)."""
    from cfpd_foam.validation.meshlevels import with_ext

    assert with_ext(tmp_path / "bend_0.1", ".csv") == tmp_path / "bend_0.1.csv"
    assert with_ext(tmp_path / "bend", ".json").name == "bend.json"
