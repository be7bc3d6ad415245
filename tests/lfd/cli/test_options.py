"""lfd.cli.options: numeric options are finite and within their range."""

from __future__ import annotations

import click
import pytest
from click.testing import CliRunner

from lfd.cli.options import FiniteFloat


@click.command()
@click.option("--seconds", type=FiniteFloat(0, 10))
@click.option("--timeout", type=FiniteFloat(0, 5, min_open=True))
@click.option("--any", "anything", type=FiniteFloat())
def command(seconds: float | None, timeout: float | None, anything: float | None) -> None:
    click.echo(f"{seconds} {timeout} {anything}")


@pytest.mark.parametrize(
    ("argv", "shown"),
    [
        (["--seconds", "0"], "0.0 None None"),
        (["--seconds", "10", "--timeout", "5", "--any", "-1e300"], "10.0 5.0 -1e+300"),
        (["--timeout", "1e-9"], "None 1e-09 None"),
    ],
)
def test_finite_values_in_range_pass(argv: list[str], shown: str) -> None:
    result = CliRunner().invoke(command, argv)
    assert result.exit_code == 0, result.output
    assert result.output.strip() == shown


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--seconds", "nan"], "not a finite number"),
        (["--seconds", "inf"], "not a finite number"),
        (["--any", "-inf"], "not a finite number"),
        (["--any", "NaN"], "not a finite number"),
        (["--seconds", "-1"], "not in the range"),
        (["--seconds", "10.5"], "not in the range"),
        (["--timeout", "0"], "not in the range"),
        (["--seconds", "soon"], "is not a valid float"),
    ],
)
def test_non_finite_and_out_of_range_values_are_usage_errors(argv: list[str], needle: str) -> None:
    result = CliRunner().invoke(command, argv)
    assert result.exit_code == 2
    assert needle in result.output
