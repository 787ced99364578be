<?xml version="1.0" encoding="UTF-8"?>
<!-- The paper's front-to-rear conflict in SUMO (docs/sumo.md): a SUMO lead brakes like
     aidm's front-to-rear lead (aidm.* params of "lead": from 0.6 s the deceleration ramps by
     -10 m/s^3 per 0.2 s to -6 m/s^2 and holds), the aidm vehicle follows it in lane 0.
     Positions are front bumpers (SUMO's convention). This file holds the default condition
     (15 m/s, 1.5 s bumper-to-bumper gap: lead front at 10 + 15 * 1.5 + 4.2 = 36.7 m);
     `aidm sumo front-to-rear` with a speed and a gap writes a copy with departSpeed / departPos
     of that condition. -->
<routes>
    <vType id="aidm" length="4.2" width="1.72" minGap="0.0" accel="10.0" decel="10.0" emergencyDecel="10.0" maxSpeed="50.0" color="1,0,0">
        <!-- what the driver expects of the vehicle it follows: keep its current lane (as aidm simulate front-to-rear) -->
        <param key="aidm.norms" value="own-lane"/>
        <!-- the front-to-rear scenario's driver override (aidm.world.scenarios_lib.front_to_rear) -->
        <param key="aidm.road.prediction.w_sd_model" value="0.0045"/>
    </vType>
    <vType id="lead" length="4.2" width="1.72" minGap="2.5" accel="2.6" decel="9.0" emergencyDecel="9.0" maxSpeed="50.0" color="0,0,1"/>
    <route id="straight" edges="road"/>
    <vehicle id="lead" type="lead" route="straight" depart="0.00" departLane="0" departPos="36.7" departSpeed="15.0" insertionChecks="none">
        <param key="aidm.brake.t_start" value="0.6"/>
        <param key="aidm.brake.jerk" value="-10.0"/>
        <param key="aidm.brake.decel" value="-6.0"/>
    </vehicle>
    <vehicle id="ego" type="aidm" route="straight" depart="0.00" departLane="0" departPos="10.0" departSpeed="15.0" insertionChecks="none"/>
</routes>
