"""The node kinds of ``bnb``'s integer formula tables (:class:`.search.Walk`), shared with :mod:`.relax`."""

K_ATOM, K_NOT, K_CONST, K_AND, K_OR, K_G, K_F, K_U, K_R = range(9)
