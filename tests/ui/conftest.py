# tests/ui/check.py and book_check.py drive a browser (make ui-check, make book-check): scripts,
# not part of the unit tests
collect_ignore = ["check.py", "book_check.py"]
