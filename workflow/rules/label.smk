# rules of stage label (to be written)
