"""Demonstrations: the scripted insertion used to make the learners' training data."""
