"""fleetform.control"""
