"""demcal.lab"""
