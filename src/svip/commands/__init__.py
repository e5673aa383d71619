"""Sub-commands of `svip`. Each module defines add_arguments(parser) and run(args) -> int."""
