"""``zpm <command> --help`` shows every option's default (issue 19), taken from the parser."""

import argparse

import pytest

from cosim.cli import COMMANDS, build_parser


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _help_of(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    formatter = parser._get_formatter()
    formatter.add_argument(action)
    return " ".join(formatter.format_help().split())


@pytest.mark.parametrize("name", [__import__(f"cosim.commands.{c}", fromlist=["NAME"]).NAME
                                  for c in COMMANDS])
def test_every_option_with_a_default_shows_it(name):
    parser = _subparsers()[name]
    for action in parser._actions:
        d = action.default
        if d is None or d is False or d is argparse.SUPPRESS or d == []:
            continue
        assert f"(default: {action.default})" in _help_of(parser, action), \
            (name, action.dest, _help_of(parser, action))


def test_the_defaults_issue_19_names():
    subs = _subparsers()
    text = " ".join(subs["export-ssp"].format_help().split())
    assert "guidance strategy of the exported system (default: rtac)" in text
    assert "checked as in 'zpm run' (default: 1.0)" in text
    text = " ".join(subs["report"].format_help().split())
    assert "truth (monolithic reference), cosim (the FMUs) or none (default: truth)" in text


def test_a_switch_or_a_later_resolved_default_adds_nothing():
    text = _subparsers()["run"].format_help()
    assert "(default: False)" not in text and "(default: None)" not in text


def test_the_strategy_choices_are_the_guidance_strategies():
    from cosim.cli import STRATEGIES
    from zpm_models.guidance import Strategy

    assert tuple(s.value for s in Strategy) == STRATEGIES
    for name in ("run", "truth", "mc", "export-ssp"):
        (opt,) = [a for a in _subparsers()[name]._actions if a.dest == "strategy"]
        assert tuple(opt.choices) == STRATEGIES, name
