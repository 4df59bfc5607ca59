"""demcal.grain"""
