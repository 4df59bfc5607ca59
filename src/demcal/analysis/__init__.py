"""demcal.analysis"""
