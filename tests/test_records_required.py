"""`records_dir()` of the test helpers: the tests that need ../shared/records skip when it is absent, and fail
instead when VBI_REQUIRE_RECORDS=1 (as CI sets it); the studies are not affected."""

from __future__ import annotations

import pytest

from tests import helpers


@pytest.fixture
def no_records(tmp_path, monkeypatch):
    absent = tmp_path / "shared" / "records"
    monkeypatch.setattr(helpers, "RECORDS", absent)
    return absent


@pytest.mark.parametrize("value", [None, "", "0"])
def test_absent_records_skip_by_default(no_records, monkeypatch, value):
    if value is None:
        monkeypatch.delenv(helpers.REQUIRE_RECORDS, raising=False)
    else:
        monkeypatch.setenv(helpers.REQUIRE_RECORDS, value)
    with pytest.raises(pytest.skip.Exception, match="is not present on this machine") as info:
        helpers.records_dir()
    assert str(no_records) in str(info.value)


def test_absent_records_fail_when_required(no_records, monkeypatch):
    monkeypatch.setenv(helpers.REQUIRE_RECORDS, "1")
    with pytest.raises(pytest.fail.Exception, match="VBI_REQUIRE_RECORDS=1 requires it") as info:
        helpers.records_dir()
    assert str(no_records) in str(info.value)


def test_bad_require_value_fails(no_records, monkeypatch):
    # a typo must not turn the requirement off quietly
    monkeypatch.setenv(helpers.REQUIRE_RECORDS, "yes")
    with pytest.raises(pytest.fail.Exception, match=r"VBI_REQUIRE_RECORDS: expected 0 or 1, got 'yes'"):
        helpers.records_dir()


@pytest.mark.parametrize("value", ["0", "1"])
def test_present_records_returned(tmp_path, monkeypatch, value):
    present = tmp_path / "records"
    present.mkdir()
    monkeypatch.setattr(helpers, "RECORDS", present)
    monkeypatch.setenv(helpers.REQUIRE_RECORDS, value)
    assert helpers.records_dir() == present


def test_studies_still_fall_back_when_required(tmp_path, monkeypatch):
    # the requirement is for the tests only: with VBI_REQUIRE_RECORDS=1 and no records anywhere it looks
    # (no $VBI_RECORDS, none beside the working directory or the source), a study finds none and goes on with
    # the synthetic generator instead of failing; with a folder beside the working directory it finds that one
    from vbi_jax.studies import _common

    monkeypatch.setenv(helpers.REQUIRE_RECORDS, "1")
    monkeypatch.delenv("VBI_RECORDS", raising=False)
    monkeypatch.setattr(_common, "__file__", str(tmp_path / "src" / "vbi_jax" / "studies" / "_common.py"))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert _common.find_records_dir() is None
    (tmp_path / "shared" / "records").mkdir(parents=True)
    assert _common.find_records_dir() == tmp_path / "shared" / "records"
