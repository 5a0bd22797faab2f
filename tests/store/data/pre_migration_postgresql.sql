-- The schema Base.metadata.create_all made before migrations (postgresql), frozen for tests.

CREATE TABLE missions (
	id SERIAL NOT NULL, 
	sha256 VARCHAR(64) NOT NULL, 
	content TEXT NOT NULL, 
	format VARCHAR(16) NOT NULL, 
	name VARCHAR(200), 
	created_at TIMESTAMP WITH TIME ZONE NOT NULL, 
	CONSTRAINT pk_missions PRIMARY KEY (id), 
	CONSTRAINT uq_missions_sha256 UNIQUE (sha256)
);

CREATE TABLE vehicles (
	id SERIAL NOT NULL, 
	key VARCHAR(200) NOT NULL, 
	system_id INTEGER NOT NULL, 
	component_id INTEGER NOT NULL, 
	name VARCHAR(200), 
	created_at TIMESTAMP WITH TIME ZONE NOT NULL, 
	last_seen_at TIMESTAMP WITH TIME ZONE NOT NULL, 
	CONSTRAINT pk_vehicles PRIMARY KEY (id), 
	CONSTRAINT uq_vehicles_key UNIQUE (key)
);

CREATE TABLE assessments (
	id SERIAL NOT NULL, 
	mission_id INTEGER NOT NULL, 
	vehicle_id INTEGER, 
	created_at TIMESTAMP WITH TIME ZONE NOT NULL, 
	risk FLOAT NOT NULL, 
	success_probability FLOAT NOT NULL, 
	threshold FLOAT NOT NULL, 
	verdict VARCHAR(32) NOT NULL, 
	engine_version VARCHAR(64) NOT NULL, 
	result JSONB NOT NULL, 
	CONSTRAINT pk_assessments PRIMARY KEY (id), 
	CONSTRAINT fk_assessments_mission_id_missions FOREIGN KEY(mission_id) REFERENCES missions (id), 
	CONSTRAINT fk_assessments_vehicle_id_vehicles FOREIGN KEY(vehicle_id) REFERENCES vehicles (id)
);

CREATE INDEX ix_assessments_mission_id ON assessments (mission_id);

CREATE INDEX ix_assessments_vehicle_id ON assessments (vehicle_id);

CREATE TABLE flights (
	id SERIAL NOT NULL, 
	vehicle_id INTEGER NOT NULL, 
	mission_id INTEGER, 
	started_at TIMESTAMP WITH TIME ZONE NOT NULL, 
	ended_at TIMESTAMP WITH TIME ZONE, 
	CONSTRAINT pk_flights PRIMARY KEY (id), 
	CONSTRAINT fk_flights_vehicle_id_vehicles FOREIGN KEY(vehicle_id) REFERENCES vehicles (id), 
	CONSTRAINT fk_flights_mission_id_missions FOREIGN KEY(mission_id) REFERENCES missions (id)
);

CREATE INDEX ix_flights_vehicle_id ON flights (vehicle_id);

CREATE TABLE assessment_risks (
	id SERIAL NOT NULL, 
	assessment_id INTEGER NOT NULL, 
	leg INTEGER, 
	cause VARCHAR(32) NOT NULL, 
	outcome VARCHAR(32) NOT NULL, 
	risk FLOAT NOT NULL, 
	CONSTRAINT pk_assessment_risks PRIMARY KEY (id), 
	CONSTRAINT fk_assessment_risks_assessment_id_assessments FOREIGN KEY(assessment_id) REFERENCES assessments (id)
);

CREATE INDEX ix_assessment_risks_assessment_id ON assessment_risks (assessment_id);

CREATE TABLE events (
	id SERIAL NOT NULL, 
	kind VARCHAR(32) NOT NULL, 
	vehicle_id INTEGER, 
	flight_id INTEGER, 
	monotonic_s FLOAT NOT NULL, 
	wall_time TIMESTAMP WITH TIME ZONE NOT NULL, 
	details JSONB NOT NULL, 
	CONSTRAINT pk_events PRIMARY KEY (id), 
	CONSTRAINT fk_events_vehicle_id_vehicles FOREIGN KEY(vehicle_id) REFERENCES vehicles (id), 
	CONSTRAINT fk_events_flight_id_flights FOREIGN KEY(flight_id) REFERENCES flights (id)
);

CREATE INDEX ix_events_flight_id ON events (flight_id);

CREATE INDEX ix_events_kind ON events (kind);

CREATE INDEX ix_events_vehicle_id ON events (vehicle_id);

CREATE TABLE gain_sets (
	id SERIAL NOT NULL, 
	matrix JSONB NOT NULL, 
	origin VARCHAR(32) NOT NULL, 
	cause VARCHAR(32) NOT NULL, 
	outcome VARCHAR(32), 
	status VARCHAR(32) NOT NULL, 
	gain_id INTEGER, 
	risk FLOAT, 
	assessment_id INTEGER, 
	vehicle_id INTEGER, 
	flight_id INTEGER, 
	details JSONB NOT NULL, 
	created_at TIMESTAMP WITH TIME ZONE NOT NULL, 
	updated_at TIMESTAMP WITH TIME ZONE NOT NULL, 
	CONSTRAINT pk_gain_sets PRIMARY KEY (id), 
	CONSTRAINT fk_gain_sets_assessment_id_assessments FOREIGN KEY(assessment_id) REFERENCES assessments (id), 
	CONSTRAINT fk_gain_sets_vehicle_id_vehicles FOREIGN KEY(vehicle_id) REFERENCES vehicles (id), 
	CONSTRAINT fk_gain_sets_flight_id_flights FOREIGN KEY(flight_id) REFERENCES flights (id)
);

CREATE INDEX ix_gain_sets_assessment_id ON gain_sets (assessment_id);

CREATE INDEX ix_gain_sets_flight_id ON gain_sets (flight_id);

CREATE INDEX ix_gain_sets_vehicle_id ON gain_sets (vehicle_id);
