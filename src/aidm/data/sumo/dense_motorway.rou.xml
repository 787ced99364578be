<?xml version="1.0" encoding="UTF-8"?>
<!-- Dense motorway traffic (docs/sumo.md): 36 SUMO vehicles (Krauss, sigma 0.5, speed factor
     N(1, 0.1)) spread over the first 900 m of the three lanes at t = 0, a flow of 1800 veh/h
     entering at the west end, and 3 aidm vehicles among them (one per lane). Random braking
     events of the SUMO leaders of aidm vehicles come from aidm (RandomBraking); SUMO's own
     randomness (sigma, speed factors) from its seed. Generated once (fixed layout) and shipped; the placed vehicles skip SUMO's insertion checks
     (they are at least 30 m apart) so that all of them are on the road at t = 0. -->
<routes>
    <vType id="aidm" length="4.2" width="1.72" minGap="0.0" accel="10.0" decel="10.0" emergencyDecel="10.0" maxSpeed="50.0" color="1,0,0"/>
    <vType id="car" length="4.2" width="1.72" minGap="2.5" accel="2.6" decel="4.5" emergencyDecel="9.0" sigma="0.5" speedFactor="normc(1,0.1,0.7,1.3)" maxSpeed="50.0"/>
    <route id="east" edges="m1 m2"/>
    <vehicle id="car0" type="car" route="east" depart="0.00" departLane="0" departPos="40.0" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car1" type="car" route="east" depart="0.00" departLane="1" departPos="50.0" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="car2" type="car" route="east" depart="0.00" departLane="2" departPos="60.0" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car3" type="car" route="east" depart="0.00" departLane="2" departPos="110.9" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car4" type="car" route="east" depart="0.00" departLane="1" departPos="112.3" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="car5" type="car" route="east" depart="0.00" departLane="0" departPos="112.4" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car6" type="car" route="east" depart="0.00" departLane="0" departPos="168.5" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car7" type="car" route="east" depart="0.00" departLane="1" departPos="187.6" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="car8" type="car" route="east" depart="0.00" departLane="2" departPos="190.0" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car9" type="car" route="east" depart="0.00" departLane="0" departPos="224.7" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car10" type="car" route="east" depart="0.00" departLane="2" departPos="248.8" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car11" type="car" route="east" depart="0.00" departLane="1" departPos="261.2" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="aidm0" type="aidm" route="east" depart="0.00" departLane="0" departPos="300.0" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car12" type="car" route="east" depart="0.00" departLane="2" departPos="315.1" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car13" type="car" route="east" depart="0.00" departLane="1" departPos="340.3" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="car14" type="car" route="east" depart="0.00" departLane="0" departPos="344.4" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car15" type="car" route="east" depart="0.00" departLane="2" departPos="368.8" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car16" type="car" route="east" depart="0.00" departLane="1" departPos="391.2" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="car17" type="car" route="east" depart="0.00" departLane="0" departPos="417.7" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car18" type="car" route="east" depart="0.00" departLane="2" departPos="420.1" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="aidm1" type="aidm" route="east" depart="0.00" departLane="1" departPos="450.0" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="car19" type="car" route="east" depart="0.00" departLane="2" departPos="470.4" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car20" type="car" route="east" depart="0.00" departLane="0" departPos="490.6" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car21" type="car" route="east" depart="0.00" departLane="1" departPos="526.0" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="car22" type="car" route="east" depart="0.00" departLane="2" departPos="538.4" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car23" type="car" route="east" depart="0.00" departLane="0" departPos="541.9" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car24" type="car" route="east" depart="0.00" departLane="1" departPos="579.9" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="aidm2" type="aidm" route="east" depart="0.00" departLane="2" departPos="600.0" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car25" type="car" route="east" depart="0.00" departLane="0" departPos="612.4" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car26" type="car" route="east" depart="0.00" departLane="1" departPos="647.8" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="car27" type="car" route="east" depart="0.00" departLane="0" departPos="677.4" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car28" type="car" route="east" depart="0.00" departLane="2" departPos="679.7" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car29" type="car" route="east" depart="0.00" departLane="1" departPos="723.0" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="car30" type="car" route="east" depart="0.00" departLane="0" departPos="746.5" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car31" type="car" route="east" depart="0.00" departLane="2" departPos="755.2" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car32" type="car" route="east" depart="0.00" departLane="1" departPos="801.7" departSpeed="28.0" insertionChecks="none"/>
    <vehicle id="car33" type="car" route="east" depart="0.00" departLane="2" departPos="817.9" departSpeed="31.0" insertionChecks="none"/>
    <vehicle id="car34" type="car" route="east" depart="0.00" departLane="0" departPos="825.1" departSpeed="25.0" insertionChecks="none"/>
    <vehicle id="car35" type="car" route="east" depart="0.00" departLane="1" departPos="862.6" departSpeed="28.0" insertionChecks="none"/>
    <flow id="inflow" type="car" route="east" begin="0.00" end="3600.00" vehsPerHour="1800" departLane="best" departSpeed="max"/>
</routes>
