"""The fork server's first preload (:data:`de_distill.parallel.PRELOAD`): the server dies with
the process that started it, also while it is still importing the rest, so a killed run leaves
no server behind. Importing this anywhere else does nothing."""

import os

from de_distill.parallel import CLIENT_VARIABLE, die_with_parent

if os.environ.get(CLIENT_VARIABLE) == str(os.getppid()):
    die_with_parent(os.getppid())
