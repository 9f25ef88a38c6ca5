"""The suite's own scheduling: the order conftest hands files out in is the order xdist keeps."""

import tomllib

from conftest import ROOT, SLOWEST_FIRST


def test_the_slowest_first_list_names_test_files_and_xdist_keeps_its_order():
    names = {p.name for p in (ROOT / "tests").glob("test_*.py")}
    assert set(SLOWEST_FIRST) <= names, sorted(set(SLOWEST_FIRST) - names)  # a renamed file would just run last
    assert len(set(SLOWEST_FIRST)) == len(SLOWEST_FIRST)
    opts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["addopts"].split()
    # without it, xdist sorts the files by their number of tests (the single-test heavy ones would run last)
    assert "--dist" in opts and opts[opts.index("--dist") + 1] == "loadfile" and "--no-loadscope-reorder" in opts
