# rules of stage ddm (to be written)
