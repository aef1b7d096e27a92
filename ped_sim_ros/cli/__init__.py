"""The ``ped-sim`` command: ``main`` (the parser) and one module per subcommand, each
with ``add_arguments(parser)`` and ``main(args) -> exit status``."""
