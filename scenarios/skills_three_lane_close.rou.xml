<?xml version="1.0" encoding="UTF-8"?>
<!-- Stage 1 on the three-lane road with cars in view and beside: skills_three_lane_traffic.rou.xml
     plus robot-like SUMO cars ("peer": a robot's size and colour, 0.10 m/s) 0.6-1.5 m ahead in the lanes
     next to each robot, so that lane changes are learned with robots close in the target lane, as
     three_lane.sumocfg has them. The skills of skills_three_lane_traffic overshoot into the next lane
     there: their lane change drives through the gap these cars leave. -->
<routes>
    <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1">
        <param key="hero_sumo.role" value="learner"/>
    </vType>
    <vType id="pacer" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.10" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.3,0.1"/>
    <vType id="runner" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.16" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.8,0.1"/>
    <vType id="peer" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.10" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1"/>
    <route id="straight" edges="road"/>
    <vehicle id="skill_0" type="robot" route="straight" depart="0" departLane="0" departPos="1.0"/>
    <vehicle id="skill_1" type="robot" route="straight" depart="0" departLane="1" departPos="4.0"/>
    <vehicle id="skill_2" type="robot" route="straight" depart="0" departLane="2" departPos="7.0"/>
    <vehicle id="pacer_0" type="pacer" route="straight" depart="0" departLane="0" departPos="2.0" departSpeed="0.08"/>
    <vehicle id="runner_1" type="runner" route="straight" depart="0" departLane="1" departPos="4.6" departSpeed="0.1"/>
    <vehicle id="pacer_2" type="pacer" route="straight" depart="0" departLane="2" departPos="8.0" departSpeed="0.08"/>
    <vehicle id="peer_0a" type="peer" route="straight" depart="0" departLane="1" departPos="1.6" departSpeed="0.08"/>
    <vehicle id="peer_0b" type="peer" route="straight" depart="0" departLane="1" departPos="2.5" departSpeed="0.08"/>
    <vehicle id="peer_1a" type="peer" route="straight" depart="0" departLane="0" departPos="4.7" departSpeed="0.08"/>
    <vehicle id="peer_1b" type="peer" route="straight" depart="0" departLane="2" departPos="4.9" departSpeed="0.08"/>
    <vehicle id="peer_2a" type="peer" route="straight" depart="0" departLane="1" departPos="7.6" departSpeed="0.08"/>
</routes>
