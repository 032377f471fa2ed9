# rules of stage render (to be written)
def render_targets():
    return []
