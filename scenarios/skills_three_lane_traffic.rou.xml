<?xml version="1.0" encoding="UTF-8"?>
<!-- Stage 1 on the three-lane road with cars in view: the robots of skills_three_lane.rou.xml and a
     SUMO car ahead of each, as skills_traffic.rou.xml does on the two-lane road. The skills trained
     alone on this road leave it under the rule policy in three_lane (0.48 of the episodes), and the
     two-lane road's skills with cars in view vary from set to set there (0.63, 0.00, 0.17). -->
<routes>
    <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1">
        <param key="hero_sumo.role" value="learner"/>
    </vType>
    <vType id="pacer" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.10" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.3,0.1"/>
    <vType id="runner" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.16" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.8,0.1"/>
    <route id="straight" edges="road"/>
    <vehicle id="skill_0" type="robot" route="straight" depart="0" departLane="0" departPos="1.0"/>
    <vehicle id="skill_1" type="robot" route="straight" depart="0" departLane="1" departPos="4.0"/>
    <vehicle id="skill_2" type="robot" route="straight" depart="0" departLane="2" departPos="7.0"/>
    <vehicle id="pacer_0" type="pacer" route="straight" depart="0" departLane="0" departPos="2.0" departSpeed="0.08"/>
    <vehicle id="runner_1" type="runner" route="straight" depart="0" departLane="1" departPos="4.6" departSpeed="0.1"/>
    <vehicle id="pacer_2" type="pacer" route="straight" depart="0" departLane="2" departPos="8.0" departSpeed="0.08"/>
</routes>
