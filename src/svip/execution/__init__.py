"""Running plans on the cell: the executive and the cell interfaces it drives."""
