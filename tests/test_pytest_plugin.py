"""The pytest plugin (`sim_validate.pytest_plugin`): model files collected as one test case
per chain and verdict, failures explained with their cause, JUnit XML for CI systems."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from conftest import altered_bundled, default_softness

from mjcf.bundled import BUNDLED

pytest_plugins = ["pytester"]

# The plugin runs in-process here (pytester.runpytest), as a project's CI would run it
# from its root: the bundled models copied into the project's `mjcf/`.
BUNDLED_FILES = sorted(m.path.name for m in BUNDLED.values())


@pytest.fixture
def project(pytester: pytest.Pytester) -> pytest.Pytester:
    models = pytester.mkdir("mjcf")
    for m in BUNDLED.values():
        (models / m.path.name).write_text(m.path.read_text())
    return pytester


def _cases(report: Path) -> dict[str, ET.Element]:
    """JUnit test cases by 'classname::name' (pytest writes `mjcf/x.xml::chain::verdict` as
    classname `mjcf.x.xml.chain`, name `verdict`)."""
    root = ET.parse(report).getroot()
    return {f"{c.get('classname')}::{c.get('name')}": c for c in root.iter("testcase")}


@pytest.mark.slow
def test_one_case_per_verdict_and_only_the_soft_closure_fails(project: pytest.Pytester) -> None:
    soft = altered_bundled(project.path, "cylinder-crank", default_softness, "soft")
    soft.rename(project.path / "soft.xml")
    models = [f"mjcf/{f}" for f in BUNDLED_FILES]
    result = project.runpytest(
        "--sim-validate", *models, "soft.xml", "--junitxml=r.xml", "-p", "no:cacheprovider"
    )
    cases = _cases(project.path / "r.xml")
    names = sorted(cases)
    # Every model: geometry, kinematics, dynamics; a cylinder crank also dead-centre.
    expected = {"mjcf.cylinder_crank.xml.cylinder-crank": 4, "mjcf.four_bar.xml.four-bar": 3}
    expected |= {"mjcf.slider_crank.xml.slider-crank": 3, "mjcf.excavator.xml.excavator": 3}
    expected |= {"soft.xml.soft": 4}
    for classname, count in expected.items():
        assert sum(n.startswith(classname + "::") for n in names) == count, names
    assert len(names) == sum(expected.values()), names
    failed = {n: c for n, c in cases.items() if c.find("failure") is not None}
    assert sorted(failed) == ["soft.xml.soft::dead-centre", "soft.xml.soft::dynamics"], names
    for case in failed.values():
        message = case.find("failure").get("message", "") + (case.find("failure").text or "")
        assert "cause: compliance" in message, message
    result.assert_outcomes(passed=15, failed=2)


def test_a_model_that_cannot_be_judged_is_one_failing_load_item(pytester: pytest.Pytester) -> None:
    bad = pytester.path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint/></body></worldbody>")  # unclosed
    result = pytester.runpytest("--sim-validate", str(bad), "-p", "no:cacheprovider")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*bad.xml::load*"])
    assert "Traceback" not in result.stdout.str()


def test_collect_only_reads_models_and_simulates_nothing(project: pytest.Pytester) -> None:
    result = project.runpytest(
        "--sim-validate", "--collect-only", "-q", "mjcf", "-p", "no:cacheprovider"
    )
    result.stdout.fnmatch_lines(["mjcf/cylinder_crank.xml::cylinder-crank::geometry"])
    result.stdout.fnmatch_lines(["mjcf/excavator.xml::excavator::dynamics"])
    assert result.ret == 0


def test_other_xml_and_runs_without_the_option_are_left_alone(project: pytest.Pytester) -> None:
    reports = project.mkdir("reports")
    (reports / "r.xml").write_text('<?xml version="1.0"?>\n<!-- a JUnit report -->\n<testsuites/>')
    no_tests = pytest.ExitCode.NO_TESTS_COLLECTED
    assert project.runpytest("--sim-validate", "reports", "-p", "no:cacheprovider").ret == no_tests
    assert project.runpytest("mjcf", "-p", "no:cacheprovider").ret == no_tests


def test_the_fixture_fails_a_test_with_the_explanation(pytester: pytest.Pytester) -> None:
    soft = altered_bundled(pytester.path, "cylinder-crank", default_softness, "soft")
    soft = soft.rename(pytester.path / "soft.xml")
    pytester.makepyfile(
        f"""
        def test_soft(sim_validate):
            sim_validate({str(soft)!r})

        def test_soft_reports(sim_validate):
            (report,) = sim_validate({str(soft)!r}, check=False)
            assert report.verdicts["dynamics"].cause == "compliance"
        """
    )
    result = pytester.runpytest("--sim-validate-duration", "0.5", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines(["*soft: dynamics failed*", "*cause: compliance*"])
