# rules of stage evaluate (to be written)
