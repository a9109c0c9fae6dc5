"""The `icprl view` subcommand's plugin: it registers the command when the CLI loads its commands, so that finding
plugins (every worker does) never imports the site builder, its web server or PIL."""

from icprl_core import hookimpl


@hookimpl
def icprl_register_commands(cli):
    from icprl_core.builtins.view import view

    cli.add_command(view)
