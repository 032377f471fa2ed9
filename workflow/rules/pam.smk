# rules of stage pam (to be written)
