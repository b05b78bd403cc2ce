"""Rules shared by every subcommand: one parser convention, one option rule, one line
per error. Each case failed before the shared helpers of ``rwsteer.cli._args`` existed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rwsteer.cli import main
from rwsteer.design import DEFAULT_REGION


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rwsteer: error: "), err
    return lines[0]


def test_bare_command_prints_usage_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys)
    assert code == 2 and out == ""
    assert err.startswith("usage: rwsteer") and "study" in err
    assert err.strip().endswith("rwsteer: error: a command is required")


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (
            ["design", "--method", "lqr", "--speeds", "-5:5:1"],
            "START = -5 m/s; allowed: in [0.01, 100]",
        ),
        (["linearize", "--system", "sbw", "--speed", "-1e-3"], "speed = -0.001 m/s"),
        (["study", "--speeds", "-1:2:1"], "START = -1 m/s"),
    ],
)
def test_negative_numbers_are_values_not_options(
    capsys: pytest.CaptureFixture[str], argv: list[str], words: str
) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert words in one_error_line(err)


def test_options_are_never_abbreviated(capsys: pytest.CaptureFixture[str]) -> None:
    # --speed is an option of its own elsewhere; for certify it must not mean --speeds
    code, _, err = run(capsys, "certify", "--speed", "10", "--damping", "2")
    assert code == 2
    assert "--speeds" in one_error_line(err) and "required" in err
    code, _, err = run(capsys, "design", "--meth", "lqr", "--speed", "10")
    assert code == 2 and "--meth" in one_error_line(err)


def test_a_parameter_set_twice_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(
        capsys, "linearize", "--system", "sbw", "--speed", "10", "--set", "C_R=1e5", "--set",
        "C_R=2e5",
    )  # fmt: skip
    assert code == 2
    assert "--set 'C_R=2e5': C_R is already set by --set 'C_R=1e5'" in one_error_line(err)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("frequency=10", {**DEFAULT_REGION.as_dict(), "frequency": 10.0}),
        ("decay=0.5", {**DEFAULT_REGION.as_dict(), "decay": 0.5}),
        ("damping_ratio=0", {**DEFAULT_REGION.as_dict(), "damping_ratio": 0.0}),
        ("zeta=0.3", {**DEFAULT_REGION.as_dict(), "damping_ratio": 0.3}),
    ],
)
def test_given_region_keys_override_the_default_the_rest_keep_it(
    capsys: pytest.CaptureFixture[str], text: str, expected: dict[str, float | None]
) -> None:
    code, out, _ = run(
        capsys, "design", "--method", "lqr", "--speed", "10", "--region", text, "--json",
        "--no-certify",
    )  # fmt: skip
    assert code == 0
    assert json.loads(out)["region"] == expected


@pytest.mark.parametrize("text", ["", " ", ",", " , "])
def test_an_empty_region_is_refused(capsys: pytest.CaptureFixture[str], text: str) -> None:
    code, _, err = run(capsys, "design", "--method", "lqr", "--speed", "10", "--region", text)
    assert code == 2
    assert "is empty" in one_error_line(err)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["design", "--method", "lqr", "--speed", "10", "--damping", "3"], "damping = 3.0"),
        (["design", "--method", "emulation", "--speed", "10", "--rho", "5"], "rho = 5.0"),
        (["design", "--method", "lqr", "--speed", "10", "--no-back-emf-compensation"], "back_emf"),
    ],
)
def test_an_option_the_method_does_not_use_is_an_error(
    capsys: pytest.CaptureFixture[str], argv: list[str], words: str
) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2
    line = one_error_line(err)
    assert words in line and "does not apply to method" in line


def test_a_non_empty_output_folder_is_refused_with_the_cli_advice(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    code, _, err = run(capsys, "export-c", "--method", "lqr", "--out", str(tmp_path))
    assert code == 2
    line = one_error_line(err)
    assert f"output folder {str(tmp_path)!r} is not empty; add --force to overwrite" in line
    assert "force=True" not in line  # the library's wording stays in the library
    assert (tmp_path / "notes.txt").read_text() == "mine"
