print('SKIP: not yet'); import sys; sys.exit(77)
