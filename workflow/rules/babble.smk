# rules of stage babble (to be written)
