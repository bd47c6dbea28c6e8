"""The ``stepcli`` command line: parses options, calls :mod:`stepcli.api`, prints.

No algorithm lives here. Exit codes: 0 success, 1 bad data (a malformed file,
an impossible request on these clips, a diff over tolerance), 2 bad usage,
130 interrupted. Errors are one line on stderr, never a traceback (set
``STEPCLI_DEBUG=1`` to see one for an internal error).
"""

import os
import sys

import click

from . import __version__, diff
from .errors import StepcliError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="stepcli")
def cli():
    """Make a character step between two standing motion-capture clips."""


@cli.command("diff")
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", type=click.Path(dir_okay=False))
@click.option("--tol-pos", type=click.FloatRange(min=0.0), default=diff.DEFAULT_TOL_POS, show_default=True,
              help="Largest allowed world joint-position difference, file units.")
@click.option("--tol-rot", type=click.FloatRange(min=0.0), default=diff.DEFAULT_TOL_ROT, show_default=True,
              help="Largest allowed local joint-rotation difference, degrees.")
@click.option("--json", "as_json", is_flag=True, help="Print the full result as JSON (for CI).")
@click.pass_context
def diff_command(ctx, a, b, tol_pos, tol_rot, as_json):
    """Compare clips A and B of one skeleton: exit 0 if they match within tolerance, 1 if not, 2 if unreadable."""
    result = diff.compare_files(a, b, tol_pos, tol_rot)
    click.echo(diff.to_json(result) if as_json else diff.format_text(result), nl=False)
    ctx.exit(0 if result["ok"] else 1)


def main(argv=None) -> int:
    """Console entry point: run the command, turn errors into one line and an exit code."""
    try:
        # Outside standalone mode click returns (not raises) the code of ctx.exit(n).
        code = cli.main(args=argv, prog_name="stepcli", standalone_mode=False)
        return code if isinstance(code, int) else 0
    except click.exceptions.Exit as e:
        return e.exit_code
    except click.ClickException as e:
        click.echo(f"stepcli: error: {e.format_message()}", err=True)
        return e.exit_code
    except StepcliError as e:
        click.echo(f"stepcli: error: {e}", err=True)
        return e.exit_code
    except (KeyboardInterrupt, click.Abort):
        click.echo("stepcli: interrupted", err=True)
        return 130
    except BrokenPipeError:
        return 1
    except Exception as e:  # an internal bug: say so in one line, keep the traceback opt-in
        if os.environ.get("STEPCLI_DEBUG"):
            raise
        click.echo(f"stepcli: internal error: {type(e).__name__}: {e} (STEPCLI_DEBUG=1 shows the traceback)", err=True)
        return 1


def entry():
    """The ``stepcli`` console script."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
