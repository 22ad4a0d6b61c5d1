overstep_module(NAME planning DEPENDS model control)
