"""The ground risk service: assessment, arm gate, hazard detection and response per vehicle.

Joins the engine, the scenarios, the mission model, the maps, the link and the store; draws
no figures, decodes no MAVLink fields and serves no HTTP (the API does, on top of it).
"""
