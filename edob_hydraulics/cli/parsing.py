"""An argument parser for the command lines whose every error is one line and exit code 2."""

import argparse

EXIT_USAGE = 2


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose error is one line, with where to find the usage."""

    def error(self, message):
        """Print ``<program>: error: <message> (see <prog> --help)`` and exit with status 2."""
        program = self.prog.split()[0]   # a subcommand's prog is 'program subcommand'
        self.exit(EXIT_USAGE, f'{program}: error: {" ".join(message.split())} '
                              f'(see {self.prog} --help)\n')
