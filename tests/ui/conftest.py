# tests/ui/check.py drives a browser (make ui-check); it is a script, not part of the unit tests
collect_ignore = ["check.py"]
