"""The ``aidm`` application: the top-level typer group and the order of its commands.

Each command lives in the module of its group (``aidm.cli.simulate``, ``animate``, ``bench``,
``config``, ``sweep``, ``results``, ``validate``, ``fit``, ``sumo``); this module only assembles them.
The console script ``aidm`` is ``aidm.cli:app`` (``aidm.cli`` hands out this module's ``app``);
``python -m aidm.cli`` runs ``main``.
"""

from __future__ import annotations

import sys

import typer
from typer.core import TyperGroup
from typer.exceptions import TyperException

from aidm.cli import animate, bench, config, fit, identify, results, simulate, sumo, sweep, validate
from aidm.cli.common import EXIT_BAD_INPUT, print_error


class _OneLineErrors(TyperGroup):
    """Top-level group that reports command-line parse errors (wrong option types, unknown
    options) as one ``error: <field>: <problem>`` line with exit code 2 instead of a usage
    panel; help and the no-argument help page are shown as usual."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except typer.Abort:
            typer.echo("Aborted!", err=True)
            sys.exit(1)
        except TyperException as e:
            if type(e).__name__ == "NoArgsIsHelpError":
                e.show()
                sys.exit(getattr(e, "exit_code", EXIT_BAD_INPUT))
            param = getattr(e, "param", None)
            field = getattr(param, "name", None) or getattr(e, "option_name", None) or "usage"
            print_error(str(field), getattr(e, "message", str(e)))
            sys.exit(getattr(e, "exit_code", EXIT_BAD_INPUT))
        sys.exit(rv if isinstance(rv, int) else 0)


app = typer.Typer(
    cls=_OneLineErrors,
    help="Active-inference driver model (Schumann et al., Nat. Commun. 2026): simulate, benchmark, configure, run experiments, query results, report.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.add_typer(simulate.simulate_app, name="simulate")
app.add_typer(config.config_app, name="config")

# The order of the help page's command list.
COMMANDS = (
    ("animate", animate.animate_command),
    ("bench", bench.bench_command),
    ("run", sweep.run_command),
    ("query", results.query_command),
    ("report", results.report_command),
    ("validate", validate.validate_command),
    ("reproduce", sweep.reproduce_command),
    ("fit", fit.fit_command),
    ("gsa", fit.gsa_command),
    ("identify", identify.identify_command),
    ("sumo", sumo.sumo_command),
)
for _name, _callback in COMMANDS:
    app.command(_name)(_callback)


def main() -> None:
    """Run the ``aidm`` command line on ``sys.argv`` (exits)."""
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
