<?xml version='1.0' encoding='UTF-8'?>
<Agent format="gapbench.genotype/1" species="predator" name="standard-predator-20">
  <Chassis>
    <ChassisConnection row="9" column="4">
      <Brick size="12" orientation="Y">
        <ParentConnection peg="6"/>
        <BrickConnection peg="10" orientation="Above">
          <Brick size="8" orientation="Y">
            <ParentConnection peg="3"/>
            <BrickConnection peg="3" orientation="Below">
              <Brick size="4" orientation="Y">
                <ParentConnection peg="2"/>
                <BrickConnection peg="1" orientation="Above">
                  <Brick size="16" orientation="X">
                    <ParentConnection peg="8"/>
                  </Brick>
                </BrickConnection>
              </Brick>
            </BrickConnection>
            <BrickConnection peg="3" orientation="Above">
              <Brick size="12" orientation="Y">
                <ParentConnection peg="11"/>
              </Brick>
            </BrickConnection>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="1" orientation="Above">
          <Brick size="4" orientation="Y">
            <ParentConnection peg="1"/>
            <SensorConnection peg="2">
              <Sensor type="Brush" id="Brush2" orientation="forward">
                <ParentConnection peg="4"/>
              </Sensor>
            </SensorConnection>
          </Brick>
        </BrickConnection>
      </Brick>
    </ChassisConnection>
    <ChassisConnection row="11" column="11">
      <Brick size="12" orientation="X">
        <ParentConnection peg="1"/>
        <BrickConnection peg="5" orientation="Above">
          <Brick size="16" orientation="Y">
            <ParentConnection peg="1"/>
            <BrickConnection peg="11" orientation="Above">
              <Brick size="8" orientation="X">
                <ParentConnection peg="2"/>
              </Brick>
            </BrickConnection>
            <BrickConnection peg="6" orientation="Below">
              <Brick size="8" orientation="X">
                <ParentConnection peg="8"/>
                <BrickConnection peg="1" orientation="Above">
                  <Brick size="12" orientation="Y">
                    <ParentConnection peg="3"/>
                  </Brick>
                </BrickConnection>
                <BrickConnection peg="7" orientation="Above">
                  <Brick size="8" orientation="X">
                    <ParentConnection peg="7"/>
                  </Brick>
                </BrickConnection>
              </Brick>
            </BrickConnection>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="6" orientation="Above">
          <Brick size="12" orientation="Y">
            <ParentConnection peg="3"/>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="1" orientation="Above">
          <Brick size="4" orientation="Y">
            <ParentConnection peg="3"/>
          </Brick>
        </BrickConnection>
        <BrickConnection peg="6" orientation="Above">
          <Brick size="6" orientation="X">
            <ParentConnection peg="2"/>
          </Brick>
        </BrickConnection>
        <SensorConnection peg="9">
          <Sensor type="IR" id="IR1" orientation="forward">
            <ParentConnection peg="5"/>
          </Sensor>
        </SensorConnection>
      </Brick>
    </ChassisConnection>
    <ChassisConnection row="4" column="11">
      <Brick size="16" orientation="X">
        <ParentConnection peg="11"/>
        <SensorConnection peg="6">
          <Sensor type="IR" id="IR2" orientation="backward">
            <ParentConnection peg="2"/>
          </Sensor>
        </SensorConnection>
      </Brick>
    </ChassisConnection>
    <ChassisConnection row="10" column="8">
      <Brick size="16" orientation="X">
        <ParentConnection peg="13"/>
        <BrickConnection peg="3" orientation="Above">
          <Brick size="12" orientation="X">
            <ParentConnection peg="3"/>
            <BrickConnection peg="9" orientation="Below">
              <Brick size="12" orientation="X">
                <ParentConnection peg="7"/>
              </Brick>
            </BrickConnection>
          </Brick>
        </BrickConnection>
        <SensorConnection peg="12">
          <Sensor type="Brush" id="Brush1" orientation="forward">
            <ParentConnection peg="6"/>
          </Sensor>
        </SensorConnection>
      </Brick>
    </ChassisConnection>
    <ChassisConnection row="15" column="10">
      <Brick size="8" orientation="Y">
        <ParentConnection peg="4"/>
      </Brick>
    </ChassisConnection>
  </Chassis>
  <Controller>
    <Hidden name="H0" threshold="0.25655037402767356">
      <Input from="IR1" weight="-1.5581163995352196"/>
      <Input from="IR2" weight="-1.5789858726852755"/>
      <Input from="IR3" weight="0.5463488738950555"/>
      <Input from="IR4" weight="1.7110167722473397"/>
      <Input from="Brush1" weight="1.5059567207384608"/>
      <Input from="Brush2" weight="-1.0329477715187494"/>
      <Input from="Brush3" weight="-1.3313824106070804"/>
      <Input from="Brush4" weight="-0.32434401787764067"/>
      <Input from="Hall" weight="-0.8319387640093345"/>
    </Hidden>
    <Hidden name="H1" threshold="0.9211880912804891">
      <Input from="IR1" weight="-1.5897688098319085"/>
      <Input from="IR2" weight="-0.7471377719116052"/>
      <Input from="IR3" weight="0.43868122681501287"/>
      <Input from="IR4" weight="-0.010192096742656975"/>
      <Input from="Brush1" weight="-0.41941705897996906"/>
      <Input from="Brush2" weight="1.2014833677105523"/>
      <Input from="Brush3" weight="-1.1258221641617312"/>
      <Input from="Brush4" weight="1.537011913643901"/>
      <Input from="Hall" weight="-0.5272017947583731"/>
    </Hidden>
    <Hidden name="H2" threshold="0.35026296279472935">
      <Input from="IR1" weight="1.8192042046971793"/>
      <Input from="IR2" weight="0.5748270886166682"/>
      <Input from="IR3" weight="0.740292756993369"/>
      <Input from="IR4" weight="0.3166064768639014"/>
      <Input from="Brush1" weight="1.484284753038318"/>
      <Input from="Brush2" weight="0.609376276628613"/>
      <Input from="Brush3" weight="-1.237186521390727"/>
      <Input from="Brush4" weight="0.14983549587409772"/>
      <Input from="Hall" weight="1.622234855611973"/>
    </Hidden>
    <Hidden name="H3" threshold="-0.2010195016098535">
      <Input from="IR1" weight="-1.1583457770805499"/>
      <Input from="IR2" weight="-0.7395194615492127"/>
      <Input from="IR3" weight="-1.0325111443187112"/>
      <Input from="IR4" weight="0.0601128548743346"/>
      <Input from="Brush1" weight="-0.10899107553739729"/>
      <Input from="Brush2" weight="-0.7412511031185502"/>
      <Input from="Brush3" weight="-1.4122835176493846"/>
      <Input from="Brush4" weight="1.6800790861411508"/>
      <Input from="Hall" weight="-1.464491300382972"/>
    </Hidden>
    <Hidden name="H4" threshold="0.29918032755784485">
      <Input from="IR1" weight="-0.5511784655264433"/>
      <Input from="IR2" weight="-0.5224850454583159"/>
      <Input from="IR3" weight="-1.7171180728813948"/>
      <Input from="IR4" weight="1.0596338791703817"/>
      <Input from="Brush1" weight="0.5347742042450023"/>
      <Input from="Brush2" weight="0.3406147650716753"/>
      <Input from="Brush3" weight="1.3213196186697775"/>
      <Input from="Brush4" weight="0.44138342429192745"/>
      <Input from="Hall" weight="1.8966990847582519"/>
    </Hidden>
    <Hidden name="H5" threshold="-0.9063672162039726">
      <Input from="IR1" weight="-1.444634758224559"/>
      <Input from="IR2" weight="1.85481004766813"/>
      <Input from="IR3" weight="-0.7570545861367743"/>
      <Input from="IR4" weight="1.8436645053138072"/>
      <Input from="Brush1" weight="-0.45525728670254884"/>
      <Input from="Brush2" weight="-1.683652914332411"/>
      <Input from="Brush3" weight="-1.9532571118772744"/>
      <Input from="Brush4" weight="-0.8095142621241052"/>
      <Input from="Hall" weight="0.9021686076522251"/>
    </Hidden>
    <Hidden name="H6" threshold="-0.9873766991475394">
      <Input from="IR1" weight="-0.5758140477304097"/>
      <Input from="IR2" weight="1.8868285787787653"/>
      <Input from="IR3" weight="-1.6928314497616865"/>
      <Input from="IR4" weight="-1.4238745555279024"/>
      <Input from="Brush1" weight="1.422638560433171"/>
      <Input from="Brush2" weight="-0.45512939070130276"/>
      <Input from="Brush3" weight="0.07228907559974207"/>
      <Input from="Brush4" weight="0.7808222713437027"/>
      <Input from="Hall" weight="0.824419281319555"/>
    </Hidden>
    <Hidden name="H7" threshold="0.7174015984564426">
      <Input from="IR1" weight="0.6239975472195782"/>
      <Input from="IR2" weight="-1.9859138461616737"/>
      <Input from="IR3" weight="1.6243407290170908"/>
      <Input from="IR4" weight="-1.5707812865404889"/>
      <Input from="Brush1" weight="0.3065195663192739"/>
      <Input from="Brush2" weight="-1.672854722770345"/>
      <Input from="Brush3" weight="-0.4077277089336504"/>
      <Input from="Brush4" weight="0.03384434218871579"/>
      <Input from="Hall" weight="-1.3080112813192595"/>
    </Hidden>
    <Hidden name="H8" threshold="-0.8388915014204499">
      <Input from="IR1" weight="1.3062912652761764"/>
      <Input from="IR2" weight="-1.6625494537777108"/>
      <Input from="IR3" weight="1.3836900001087966"/>
      <Input from="IR4" weight="0.96883537072654"/>
      <Input from="Brush1" weight="-0.05870693545809669"/>
      <Input from="Brush2" weight="1.4100210193259253"/>
      <Input from="Brush3" weight="1.2182245472563826"/>
      <Input from="Brush4" weight="-0.9014587955188569"/>
      <Input from="Hall" weight="-1.0858714115635593"/>
    </Hidden>
    <Output name="left" lowerThreshold="-0.9520982545773427" upperThreshold="0.8249581122888949">
      <Input from="H0" weight="1.456138625366918"/>
      <Input from="H1" weight="0.31872203404764976"/>
      <Input from="H2" weight="0.4336334513125615"/>
      <Input from="H3" weight="0.9799285194953771"/>
      <Input from="H4" weight="-1.7284580474938456"/>
      <Input from="H5" weight="1.0409634836572286"/>
      <Input from="H6" weight="-0.6054197649277882"/>
      <Input from="H7" weight="0.08364361781945417"/>
      <Input from="H8" weight="-0.6601356479958307"/>
    </Output>
    <Output name="right" lowerThreshold="-0.8522795337425122" upperThreshold="0.6351748447558534">
      <Input from="H0" weight="0.37159788010450434"/>
      <Input from="H1" weight="1.649929890663553"/>
      <Input from="H2" weight="-0.549108884204605"/>
      <Input from="H3" weight="-0.781159635438966"/>
      <Input from="H4" weight="1.697193220665877"/>
      <Input from="H5" weight="1.7264427328325023"/>
      <Input from="H6" weight="-0.32793733569307415"/>
      <Input from="H7" weight="0.8814968782692891"/>
      <Input from="H8" weight="-0.15091727969957125"/>
    </Output>
  </Controller>
</Agent>
