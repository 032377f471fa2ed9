# rules of stage simulate (to be written)
