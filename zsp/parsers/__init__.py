"""Each ``zsp`` subcommand's parser: what it takes and what its ``--help`` says, one module per
subcommand (``register(subparsers)``), built without importing the work.

A parser may import :mod:`zsp.argtypes`, :mod:`zsp.options` and the libraries' ``options``
modules (plain constants) and nothing heavier; :mod:`zsp.cli` imports the subcommand's module of
:mod:`zsp.commands` only to run it. tests/test_cli_startup.py checks what ``--help`` loads.
"""
