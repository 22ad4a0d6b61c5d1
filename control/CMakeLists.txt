overstep_module(NAME control DEPENDS model)
